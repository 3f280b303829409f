set -u
cd /work/main
export JAX_COMPILATION_CACHE_DIR=$PWD/.cache/jax JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS=0 JAX_PLATFORMS=cpu AG2JAX_HOME=/tmp/s30/home
P=.venv/bin/python
for s in 0 1 2; do
  D=/tmp/s30/s$s; mkdir -p $D/ours $D/aa $D/oracle
  date; echo "== seed $s"
  [ -f $D/demos/demos.json ] || $P -u -m ag2jax make-demos --profile cpu --seed $s --hidden-copy --workers 2 --out $D/demos 2>&1 | grep -v "make-demos\] [0-9]*/"
  for v in ours aa oracle; do [ -e $D/$v/demos ] || ln -s $D/demos $D/$v/demos; done
  /usr/bin/time -f "ours pretrain %e s" $P -u -m ag2jax pretrain --profile cpu --out $D/ours --seed $s --workers 2 2>&1 | grep -v "step [0-9]*[1-9]00/"
  /usr/bin/time -f "aa pretrain %e s" $P -u -m ag2jax pretrain --profile cpu --variant agent_aware --out $D/aa --seed $s --workers 2 2>&1 | grep -v "step [0-9]*[1-9]00/"
  [ -f $D/oracle/agent_removed/manifest.json ] || $P -m ag2jax preprocess --videos $D/demos/hidden --masks none \
     --out $D/oracle/agent_removed --resolution 64 --workers 2 2>&1 | tail -1
  /usr/bin/time -f "oracle pretrain %e s" $P -u -m ag2jax pretrain --profile cpu --out $D/oracle --seed $s --workers 2 2>&1 | grep -v "step [0-9]*[1-9]00/"
done
date
E=ours=/tmp/s30/s0/ours/encoder,agent_aware=/tmp/s30/s0/aa/encoder,oracle=/tmp/s30/s0/oracle/encoder
for s in 1 2; do E=$E,ours@s$s=/tmp/s30/s$s/ours/encoder,agent_aware@s$s=/tmp/s30/s$s/aa/encoder,oracle@s$s=/tmp/s30/s$s/oracle/encoder; done
$P -u benchmarks/progress_consistency.py --resolution 32 --trajectories 3 --stride 1 --random-depth 18 \
   --encoders $E --frames-cache /tmp/s27/t2frames --out /tmp/s30/table2 2>&1 | tail -30
date
