set -u
cd /work/main
export JAX_COMPILATION_CACHE_DIR=$PWD/.cache/jax JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS=0 JAX_PLATFORMS=cpu AG2JAX_HOME=/tmp/s30/home
P=.venv/bin/python
for s in 0 1 2; do
  D=/tmp/s30/s$s/clips144; mkdir -p $D
  date; echo "== seed $s"
  [ -f $D/demos/demos.json ] || $P -u -m ag2jax make-demos --profile cpu --clips 144 --seed $s --workers 2 --out $D/demos 2>&1 | grep -v "make-demos\] [0-9]*/"
  /usr/bin/time -f "clips144 pretrain %e s" $P -u -m ag2jax pretrain --profile cpu --out $D --seed $s --workers 2 2>&1 | grep -v "step [0-9]*[1-9]00/" | tail -3
done
E=ours=/tmp/s30/s0/ours/encoder,agent_aware=/tmp/s30/s0/aa/encoder,clips144=/tmp/s30/s0/clips144/encoder
for s in 1 2; do E=$E,ours@s$s=/tmp/s30/s$s/ours/encoder,agent_aware@s$s=/tmp/s30/s$s/aa/encoder,clips144@s$s=/tmp/s30/s$s/clips144/encoder; done
$P -u benchmarks/progress_consistency.py --resolution 32 --trajectories 3 --stride 1 --random-depth 18 \
   --encoders $E --frames-cache /tmp/s27/t2frames --out /tmp/s30/table2_clips 2>&1 | tail -12
date
