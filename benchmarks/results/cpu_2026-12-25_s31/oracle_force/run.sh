set -u
cd /work/main
export JAX_PLATFORMS=cpu JAX_COMPILATION_CACHE_DIR=$PWD/.cache/jax AG2JAX_HOME=/tmp/s31/home
for t in pick_up_cube move_kettle; do for f in 500 50; do
  date; echo "== $t proxy_force=$f"
  .venv/bin/python -u -m ag2jax train --task $t --reward oracle --profile cpu --out /tmp/s31/force/$t-f$f --set proxy_force=$f 2>&1 | grep -v "^\s*$" | tail -8
done; done
date
