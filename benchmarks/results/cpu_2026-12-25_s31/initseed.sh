set -u
cd /work/main
export JAX_COMPILATION_CACHE_DIR=$PWD/.cache/jax JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS=0 JAX_PLATFORMS=cpu AG2JAX_HOME=/tmp/s31/home
P=.venv/bin/python
for s in 1 2; do
  for v in ours agent_aware; do
    date; /usr/bin/time -f "$v init$s %e s" $P -u /tmp/s31/initseed.py $v $s /tmp/s31/init/${v}_i$s 2>&1 | tail -2
  done
done
E=ours=/tmp/s30/s0/ours/encoder,agent_aware=/tmp/s30/s0/aa/encoder
for s in 1 2; do E=$E,ours@i$s=/tmp/s31/init/ours_i$s/encoder,agent_aware@i$s=/tmp/s31/init/agent_aware_i$s/encoder; done
$P -u benchmarks/progress_consistency.py --resolution 32 --trajectories 3 --stride 1 --random-depth 18 \
   --encoders $E --frames-cache /tmp/s27/t2frames --out /tmp/s31/table2_init 2>&1 | tail -30
date
