# 'cpu' profile Table II: ours against ours with every pretraining frame shifted by up to 2 px
# (augshift.py, at the profile's 32 px), each seed 0, 1, 2 on its own demos (48 lever-knob clips).
# From the repo root: bash benchmarks/results/cpu_2026-12-25_s33/table2_cpu_shift/run.sh
set -u
cd /work/main
export JAX_COMPILATION_CACHE_DIR=$PWD/.cache/jax JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS=0 JAX_PLATFORMS=cpu AG2JAX_HOME=/tmp/s33/home
P=.venv/bin/python; R=benchmarks/results/cpu_2026-12-25_s33/table2_cpu_shift; PAD=${PAD:-2}
for s in 0 1 2; do
  D=/tmp/s33/t2/s$s; mkdir -p $D/ours
  date; echo "== seed $s"
  [ -f $D/demos/demos.json ] || $P -u -m ag2jax make-demos --profile cpu --seed $s --workers 2 --out $D/demos 2>&1 | grep -v "make-demos\] [0-9]*/"
  [ -e $D/ours/demos ] || ln -s $D/demos $D/ours/demos
  [ -f $D/ours/encoder/encoder_config.json ] || /usr/bin/time -f "ours pretrain %e s" $P -u -m ag2jax pretrain --profile cpu --out $D/ours --seed $s --workers 2 2>&1 | grep -v "step [0-9]*[1-9]00/"
  [ -f $D/shift$PAD/encoder/encoder_config.json ] || /usr/bin/time -f "shift pretrain %e s" $P -u $R/augshift.py $D/ours $s $D/shift$PAD $PAD 2>&1 | tail -2
done
date
E=ours=/tmp/s33/t2/s0/ours/encoder,ours_shift$PAD=/tmp/s33/t2/s0/shift$PAD/encoder
for s in 1 2; do E=$E,ours@s$s=/tmp/s33/t2/s$s/ours/encoder,ours_shift$PAD@s$s=/tmp/s33/t2/s$s/shift$PAD/encoder; done
$P -u benchmarks/progress_consistency.py --resolution 32 --trajectories 3 --stride 1 --random-depth 18 \
   --encoders $E --frames-cache /tmp/s33/t2frames --out /tmp/s33/table2_shift 2>&1 | tail -30
date
