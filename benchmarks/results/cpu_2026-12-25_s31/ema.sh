set -u
cd /work/main
while pgrep -f initseed.sh > /dev/null; do sleep 20; done
export JAX_COMPILATION_CACHE_DIR=$PWD/.cache/jax JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS=0 JAX_PLATFORMS=cpu AG2JAX_HOME=/tmp/s31/home
P=.venv/bin/python
for s in 0 1 2; do
  date; /usr/bin/time -f "ema s$s %e s" $P -u /tmp/s31/ema.py $s 0.99 /tmp/s31/ema/ours_s$s 2>&1 | tail -2
done
E=ours=/tmp/s30/s0/ours/encoder,ours@s1=/tmp/s30/s1/ours/encoder,ours@s2=/tmp/s30/s2/ours/encoder
for s in 0 1 2; do E=$E,ema@s$s=/tmp/s31/ema/ours_s$s/encoder; done
$P -u benchmarks/progress_consistency.py --resolution 32 --trajectories 3 --stride 1 --random-depth 18 \
   --encoders $E --frames-cache /tmp/s27/t2frames --out /tmp/s31/table2_ema 2>&1 | tail -30
date
