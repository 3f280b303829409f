# 'cpu' profile, visual reward (this session's cold-start 'cpu' default encoder), front / seed 0:
# the free-body tasks the GPU profile fails, under the code's force, a tenth of it, and
# end_lost_object. Run from the repo root: bash benchmarks/results/cpu_2026-12-25_s33/free_body_cpu/run.sh
set -u
export JAX_PLATFORMS=cpu JAX_COMPILATION_CACHE_DIR=$PWD/.cache/jax AG2JAX_HOME=/tmp/s33/home
O=/tmp/s33/free
for t in ${TASKS:-stack_cube move_kettle pick_up_clutter insert_peg pick_up_kettle}; do
  for v in default proxy_force=50 end_lost_object=true; do
    S=; [ $v != default ] && S="--set $v"
    [ -f $O/$t-$v/$t-front-s0-shaped/summary.json ] && continue
    date; echo "== $t $v"
    .venv/bin/python -u -m ag2jax train --task $t --profile cpu --out $O/$t-$v $S 2>&1 \
      | grep -v "^\s*$" | grep -v "make-demos\] [0-9]*/" | tail -14
  done
done
date
