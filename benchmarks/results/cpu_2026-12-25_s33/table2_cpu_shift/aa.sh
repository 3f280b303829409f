# The agent-aware TCN with the same shift (is the gain ours' own?), then Table II of all nine.
# From the repo root, after run.sh: bash benchmarks/results/cpu_2026-12-25_s33/table2_cpu_shift/aa.sh
set -u
cd /work/main
export JAX_COMPILATION_CACHE_DIR=$PWD/.cache/jax JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS=0 JAX_PLATFORMS=cpu AG2JAX_HOME=/tmp/s33/home
P=.venv/bin/python; R=benchmarks/results/cpu_2026-12-25_s33/table2_cpu_shift
for s in 0 1 2; do
  D=/tmp/s33/t2/s$s; date; echo "== seed $s"
  [ -f $D/aa_shift2/encoder/encoder_config.json ] || /usr/bin/time -f "aa shift pretrain %e s" $P -u $R/augshift.py $D/ours $s $D/aa_shift2 2 agent_aware 2>&1 | tail -3
done
E=ours=/tmp/s33/t2/s0/ours/encoder,ours_shift2=/tmp/s33/t2/s0/shift2/encoder,agent_aware_shift2=/tmp/s33/t2/s0/aa_shift2/encoder
for s in 1 2; do E=$E,ours@s$s=/tmp/s33/t2/s$s/ours/encoder,ours_shift2@s$s=/tmp/s33/t2/s$s/shift2/encoder,agent_aware_shift2@s$s=/tmp/s33/t2/s$s/aa_shift2/encoder; done
$P -u benchmarks/progress_consistency.py --resolution 32 --trajectories 3 --stride 1 --random-depth 18 \
   --encoders $E --frames-cache /tmp/s33/t2frames --out /tmp/s33/table2_shift_aa 2>&1 | tail -30
date
