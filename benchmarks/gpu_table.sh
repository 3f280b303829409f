#!/usr/bin/env bash
# A Table I + throughput GPU session in one unattended job (one H100, ~24 min):
#
#   data       make-demos on the CPU backend (6 workers), in the background
#   train_tp   benchmarks/train_throughput.py --envs 2048,4096 (random-init ResNet50: the
#              weights do not change the cost)
#   throughput benchmarks/throughput.py at 2048 envs, 128 px (renderer variants)
#   pretrain   `python -m ag2jax pretrain --profile gpu` (ours), once the data is there
#   table      benchmarks/success_table.py over TABLE_TASKS x 3 seeds x TABLE_CAMERAS
#              (default pull_drawer x left,right: front came from the previous session)
#   extra_*    one front / seed-0 run per task in EXTRA_TASKS while the deadline allows
#
# Usage: benchmarks/gpu_table.sh OUT_DIR [--quick]
#   SUITE_MINUTES (default 24) is the deadline; a stage whose estimate would pass it is skipped.
#   TABLE_STEPS (default 1310720 = 8 PPO epochs of 163,840 steps), TABLE_TASKS, TABLE_CAMERAS,
#   TABLE_SEEDS (3), EXTRA_TASKS (comma-separated, default the nine other tasks).
#   --quick: CPU smoke run of the same sequence at tiny sizes.
# Outputs: OUT_DIR/stages.txt, OUT_DIR/<stage>.log, OUT_DIR/results/ (benchmark CSV/JSON,
#   success_table*.md/csv, and success_table_collected.* over every finished run in OUT_DIR/runs).
set -u
OUT_DIR=${1:?usage: benchmarks/gpu_table.sh OUT_DIR [--quick]}
QUICK=${2:-}
ROOT=$(cd "$(dirname "$0")/.." && pwd)
cd "$ROOT"
SUITE_DEFAULT_MINUTES=24
. "$ROOT/benchmarks/suite_lib.sh"
mkdir -p "$OUT_DIR/runs"

TABLE_TASKS=${TABLE_TASKS:-pull_drawer}
TABLE_CAMERAS=${TABLE_CAMERAS:-left,right}
TABLE_SEEDS=${TABLE_SEEDS:-3}
EXTRA_TASKS=${EXTRA_TASKS:-push_drawer,open_door,close_door,open_slide_cabinet,close_slide_cabinet,turn_on_switch,turn_off_switch,press_button,pick_up_cube}
if [ "$QUICK" = "--quick" ]; then
  PROFILE=cpu; WORKERS=2; TP_ARGS="--quick"; TTP_ARGS="--quick"
  PRE_ARGS="--steps 20 --max-minutes 0.5"; PRE_EST=120
  RUN_ARGS="--profile cpu --set num_envs=8 --set num_timesteps=400 --set num_checkpoints=2 --set eval_episodes=2"
  RUN_EST=240; TABLE_SEEDS=${TABLE_SEEDS_QUICK:-1}
else
  PROFILE=gpu; WORKERS=6
  TP_ARGS="--physics-envs 2048 --render-envs 2048 --resolutions 128 --steps 30 --repeats 3"
  TTP_ARGS="--envs 2048,4096"
  PRE_ARGS="--steps 6000 --max-minutes 3"; PRE_EST=270
  RUN_ARGS="--profile gpu --steps ${TABLE_STEPS:-1310720} --set num_checkpoints=8"
  RUN_EST=150
fi

device_info
start_data $PROFILE $WORKERS
stage train_tp 400 $PY -u benchmarks/train_throughput.py $TTP_ARGS --out "$RES"
stage throughput 120 $PY -u benchmarks/throughput.py $TP_ARGS --out "$RES"
wait $DATA_PID; log "data done rc=$? (waited until +$(( $(date +%s) - T0 ))s)"
stage pretrain $PRE_EST $PY -u -m ag2jax pretrain --profile $PROFILE $PRE_ARGS
ENC=$AG2JAX_HOME/pretrain-$PROFILE/encoder

# one process for the table (runs of a camera share compiled code); killed at the deadline,
# its finished runs are still collected below
NRUNS=$(( $(echo "$TABLE_TASKS" | tr ',' '\n' | wc -l) * TABLE_SEEDS * $(echo "$TABLE_CAMERAS" | tr ',' '\n' | wc -l) ))
LEFT=$(( DEADLINE - $(date +%s) ))
[ $LEFT -gt 60 ] && stage table 60 timeout $(( LEFT - 30 )) $PY -u benchmarks/success_table.py --tasks "$TABLE_TASKS" \
  --seeds $TABLE_SEEDS --cameras "$TABLE_CAMERAS" --encoder "$ENC" $RUN_ARGS --out "$RES" --runs "$OUT_DIR/runs"
log "table: $NRUNS runs asked"
for t in ${EXTRA_TASKS//,/ }; do
  stage extra_$t $RUN_EST timeout $RUN_EST $PY -u -m ag2jax train --task $t --camera front --seed 0 \
    --encoder "$ENC" $RUN_ARGS --out "$OUT_DIR/runs" || true
done
$PY benchmarks/success_table.py --collect "$OUT_DIR/runs" --out "$RES" >> "$OUT_DIR/collect.log" 2>&1
log "collected: $(grep -c . "$RES/success_table_collected.csv" 2>/dev/null || echo 0) lines"
cp "$AG2JAX_HOME/pretrain-$PROFILE/metrics.csv" "$RES/pretrain_metrics.csv" 2>/dev/null
log "suite done"
touch "$OUT_DIR/DONE"
