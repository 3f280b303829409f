#!/usr/bin/env bash
# The whole GPU measurement session in one unattended job (one H100, ~22 min):
#
#   data      make-demos (6 worker processes on the CPU backend) + agent removal + the
#             agent-visible copy, in the background while the GPU runs the first two stages
#   throughput, encoder      benchmarks/throughput.py (fused vs mjx caster), encoder_throughput.py
#   pretrain  `python -m ag2jax pretrain --profile gpu` (ours: agent removed + TCN), time-boxed
#   train     pull_drawer / front / seed 0 from scratch with the visual reward: time to success
#   train_tp  benchmarks/train_throughput.py with the encoder just trained
#   agent_aware, table2      the agent-aware encoder (same data, agent visible, same step count),
#             then benchmarks/progress_consistency.py (ours vs agent-aware vs random)
#   vip, table2_vip          the VIP-loss encoder and the table again with it
#
# Usage: benchmarks/gpu_suite.sh OUT_DIR [--quick]
#   Stages run in order; a stage whose time estimate would pass the deadline
#   (SUITE_MINUTES, default 22, counted from the start) is skipped and logged as such.
#   --quick: CPU smoke run of the same sequence at tiny sizes (cpu profiles, few steps).
# Outputs: OUT_DIR/stages.txt (start/end/rc/seconds of every stage), OUT_DIR/<stage>.log,
#   OUT_DIR/results/ (CSV/JSON/markdown of every benchmark, the run's metrics and summary).
set -u
OUT_DIR=${1:?usage: benchmarks/gpu_suite.sh OUT_DIR [--quick]}
QUICK=${2:-}
ROOT=$(cd "$(dirname "$0")/.." && pwd)
cd "$ROOT"
SUITE_DEFAULT_MINUTES=22
. "$ROOT/benchmarks/suite_lib.sh"

if [ "$QUICK" = "--quick" ]; then
  PROFILE=cpu; WORKERS=2
  TP_ARGS="--quick"; ENC_ARGS="--quick"; TTP_ARGS="--quick"; PC_ARGS="--quick"
  PRE_MIN=0.5; PRE_STEPS=20; TRAIN_ARGS="--profile cpu --num-envs 16 --steps 8000"; TRAIN_TIMEOUT=600
else
  PROFILE=gpu; WORKERS=6
  TP_ARGS="--physics-envs 2048 --render-envs 2048 --resolutions 128 --steps 30 --repeats 3"
  ENC_ARGS="--resolutions 128 --dtypes bfloat16 --repeats 5"
  TTP_ARGS="--envs 2048"; PC_ARGS="--resolution 128 --stride 2"
  PRE_MIN=${PRE_MIN:-3}; PRE_STEPS=6000
  TRAIN_ARGS="--profile gpu --steps ${TRAIN_STEPS:-6000000}"; TRAIN_TIMEOUT=${TRAIN_TIMEOUT:-390}
fi

device_info
# --- data, in the background on the CPU backend (keeps the GPU to the benchmarks)
start_data $PROFILE $WORKERS agent_aware

stage throughput 120 $PY -u benchmarks/throughput.py $TP_ARGS --out "$RES"
# the encoder benchmark only fills the wait for the data (its numbers exist from earlier runs)
if kill -0 $DATA_PID 2>/dev/null; then
  stage encoder 100 $PY -u benchmarks/encoder_throughput.py $ENC_ARGS --out "$RES"
fi
wait $DATA_PID; log "data done rc=$? (waited until +$(( $(date +%s) - T0 ))s)"

# --- ours, then training with it
stage pretrain $(( ${PRE_MIN%.*} * 60 + 90 )) $PY -u -m ag2jax pretrain --profile $PROFILE --steps $PRE_STEPS \
  --max-minutes $PRE_MIN
ENC=$AG2JAX_HOME/pretrain-$PROFILE/encoder
OURS_STEPS=$(tail -n 1 "$AG2JAX_HOME/pretrain-$PROFILE/metrics.csv" 2>/dev/null | cut -d, -f1 | cut -d. -f1)
log "ours pretrained for ${OURS_STEPS:-?} steps"

CASTER=mjx
if [ -f "$RES/throughput_gpu.json" ]; then
  CASTER=$($PY - "$RES/throughput_gpu.json" <<'EOF'
import json, sys
rows = [r for r in json.load(open(sys.argv[1])) if r.get("res") == 128 and r.get("rate") == r.get("rate")]
rate = {k: max((r["rate"] for r in rows if r["kind"] == f"render_rgb_{k}"), default=0) for k in ("fused", "mjx")}
print("fused" if rate["fused"] > rate["mjx"] else "mjx")
EOF
)
fi
log "reward renderer caster: $CASTER (the faster one at 128 px in the throughput stage)"
mkdir -p "$OUT_DIR/runs"
stage train $(( TRAIN_TIMEOUT + 30 )) timeout $TRAIN_TIMEOUT $PY -u -m ag2jax train --task pull_drawer --camera front \
  --seed 0 $TRAIN_ARGS --encoder "$ENC" --set render_caster=$CASTER --out "$OUT_DIR/runs"
for d in "$OUT_DIR"/runs/*/; do
  [ -d "$d" ] && cp "$d"/metrics.csv "$RES/train_metrics.csv" 2>/dev/null; cp "$d"/summary.json "$RES/train_summary.json" 2>/dev/null
  cp "$d"/config.json "$RES/train_config.json" 2>/dev/null; cp "$d"/curve.png "$RES/train_curve.png" 2>/dev/null
done

stage train_tp 150 $PY -u benchmarks/train_throughput.py $TTP_ARGS --encoder "$ENC" --out "$RES"

# --- Table II: agent-aware with the same number of updates, then VIP. The expert frames are
# rendered meanwhile by a second, small-memory process on the same GPU.
FRAMES=$OUT_DIR/frames_cache
( XLA_PYTHON_CLIENT_MEM_FRACTION=0.1 $PY -u benchmarks/progress_consistency.py $PC_ARGS --frames-only \
    --frames-cache "$FRAMES" ) > "$OUT_DIR/frames.log" 2>&1 &
FRAMES_PID=$!
stage agent_aware $(( ${PRE_MIN%.*} * 60 + 90 )) $PY -u -m ag2jax pretrain --profile $PROFILE --variant agent_aware \
  --steps ${OURS_STEPS:-$PRE_STEPS} --max-minutes $PRE_MIN
AA=$AG2JAX_HOME/pretrain-$PROFILE-agent_aware/encoder
wait $FRAMES_PID; log "expert frames done rc=$?"
stage table2 90 $PY -u benchmarks/progress_consistency.py $PC_ARGS --encoders "ours=$ENC,agent_aware=$AA" \
  --frames-cache "$FRAMES" --out "$RES/table2"
stage vip $(( ${PRE_MIN%.*} * 60 + 90 )) $PY -u -m ag2jax pretrain --profile $PROFILE --variant vip \
  --steps ${OURS_STEPS:-$PRE_STEPS} --max-minutes $PRE_MIN \
  && stage table2_vip 60 $PY -u benchmarks/progress_consistency.py $PC_ARGS --frames-cache "$FRAMES" \
       --encoders "ours=$ENC,agent_aware=$AA,vip=$AG2JAX_HOME/pretrain-$PROFILE-vip/encoder" --out "$RES/table2_vip"
for v in "" -agent_aware -vip; do
  cp "$AG2JAX_HOME/pretrain-$PROFILE$v/metrics.csv" "$RES/pretrain${v}_metrics.csv" 2>/dev/null
done
log "suite done"
touch "$OUT_DIR/DONE"
