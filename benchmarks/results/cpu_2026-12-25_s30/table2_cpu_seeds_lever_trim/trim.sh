set -u
cd /work/main
export JAX_COMPILATION_CACHE_DIR=$PWD/.cache/jax JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS=0 JAX_PLATFORMS=cpu AG2JAX_HOME=/tmp/s30/home
P=.venv/bin/python
for s in 0 1 2; do
  D=/tmp/s30/s$s; mkdir -p $D/trim; [ -e $D/trim/demos ] || ln -s $D/demos $D/trim/demos
  date; echo "== seed $s"
  [ -f $D/trim/agent_removed/manifest.json ] || $P -u -m ag2jax.data.static_trim --data $D/ours/agent_removed --out $D/trim/agent_removed 2>&1 | tail -2
  /usr/bin/time -f "trim pretrain %e s" $P -u -m ag2jax pretrain --profile cpu --out $D/trim --seed $s --workers 2 2>&1 | grep -v "step [0-9]*[1-9]00/" | tail -3
done
E=ours=/tmp/s30/s0/ours/encoder,agent_aware=/tmp/s30/s0/aa/encoder,oracle=/tmp/s30/s0/oracle/encoder,trim=/tmp/s30/s0/trim/encoder
for s in 1 2; do E=$E,ours@s$s=/tmp/s30/s$s/ours/encoder,agent_aware@s$s=/tmp/s30/s$s/aa/encoder,oracle@s$s=/tmp/s30/s$s/oracle/encoder,trim@s$s=/tmp/s30/s$s/trim/encoder; done
$P -u benchmarks/progress_consistency.py --resolution 32 --trajectories 3 --stride 1 --random-depth 18 \
   --encoders $E --frames-cache /tmp/s27/t2frames --out /tmp/s30/table2_trim 2>&1 | tail -12
date
