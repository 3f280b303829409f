set -u
cd /work/main
export JAX_PLATFORMS=cpu JAX_COMPILATION_CACHE_DIR=$PWD/.cache/jax AG2JAX_HOME=/tmp/s31/home
E=/tmp/s30/s0/ours/encoder
for t in pick_up_cube; do for v in false true; do
  date; echo "== $t end_lost_object=$v"
  .venv/bin/python -u -m ag2jax train --task $t --profile cpu --encoder $E --out /tmp/s31/lost/$t-$v --set end_lost_object=$v 2>&1 | grep -v "^\s*$" | tail -12
done; done
date
