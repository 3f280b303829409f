# Shared by the unattended GPU session scripts (gpu_suite.sh, gpu_table.sh); source it after
# setting ROOT (the repository), OUT_DIR and SUITE_DEFAULT_MINUTES. It creates OUT_DIR/results and
# sets OUT_DIR (absolute), RES (its results/), PY ($PYTHON or python3), T0 (now) and DEADLINE
# (T0 + SUITE_MINUTES, default SUITE_DEFAULT_MINUTES, in epoch seconds). Defines:
#   log MSG...                 timestamped line on stdout and in OUT_DIR/stages.txt
#   stage NAME EST_S CMD...    runs CMD with its output in OUT_DIR/NAME.log, unless starting it
#                              now would end past DEADLINE by the estimate (then logs a skip, rc 99)
#   device_info                writes OUT_DIR/device.txt (GPU, driver, JAX devices) and logs it
#   start_data PROFILE WORKERS [VARIANT...]
#                              makes the demo data on the CPU backend in the background
#                              (OUT_DIR/data.log); sets DATA_PID
mkdir -p "$OUT_DIR/results"
OUT_DIR=$(cd "$OUT_DIR" && pwd)
RES=$OUT_DIR/results
PY=${PYTHON:-python3}
T0=$(date +%s)
DEADLINE=$(( T0 + ${SUITE_MINUTES:-$SUITE_DEFAULT_MINUTES} * 60 ))
export PYTHONUNBUFFERED=1
export AG2JAX_HOME=${AG2JAX_HOME:-$ROOT/.cache/ag2home}
export JAX_COMPILATION_CACHE_DIR=${JAX_COMPILATION_CACHE_DIR:-$ROOT/.cache/jax}
export JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS=${JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS:-0.5}

log() { echo "[suite +$(( $(date +%s) - T0 ))s] $*" | tee -a "$OUT_DIR/stages.txt"; }

stage() {
  local name=$1 est=$2; shift 2
  if [ $(( $(date +%s) + est )) -gt "$DEADLINE" ]; then
    log "skip $name (estimated ${est}s would pass the deadline)"; return 99
  fi
  log "start $name: $*"
  local t=$(date +%s)
  "$@" > "$OUT_DIR/$name.log" 2>&1
  local rc=$?
  log "end $name rc=$rc $(( $(date +%s) - t ))s"
  return $rc
}

device_info() {
  { nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv,noheader 2>/dev/null || echo "no nvidia-smi"; \
    $PY -c "import jax; print(jax.__version__, jax.devices())"; } > "$OUT_DIR/device.txt" 2>&1
  log "device: $(tr '\n' ' ' < "$OUT_DIR/device.txt")"
}

start_data() {
  local profile=$1 workers=$2; shift 2
  log "start data (background): demos + agent removal${*:+ + variants $*}"
  ( set -e
    JAX_PLATFORMS=cpu $PY -m ag2jax pretrain --profile "$profile" --data-only --workers "$workers"
    for v in "$@"; do JAX_PLATFORMS=cpu $PY -m ag2jax pretrain --profile "$profile" --data-only --variant "$v"; done
  ) > "$OUT_DIR/data.log" 2>&1 &
  DATA_PID=$!
}
