#!/usr/bin/env bash
# GEOTACT's granular bed: orthotact's (rapier3d) against the same bed written with PyBullet (from
# PyPI), one core each, in one run (docs/results.md, GEOTACT's speed table).
#
#   scripts/bench_geotact.sh     # about 3 minutes after the first (PyBullet wheel download)
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
root="$(dirname "$here")"
# shellcheck source=env.sh
source "$here/env.sh"
say() { printf 'bench_geotact: %s\n' "$*" >&2; }
"$here/bootstrap.sh"

# shellcheck source=bench_venv.sh
source "$here/bench_venv.sh"
venv="$ORTHOTACT_CACHE/bench-pybullet-venv"
bench_venv "$venv" "pybullet==3.2.7 numpy" "import pybullet" --only-binary :all:

out="${ORTHOTACT_BENCH_OUT:-$root/target/bench-geotact}"
mkdir -p "$out"
out="$(cd "$out" && pwd)"
say "orthotact side: cargo bench --bench geotact (release), pinned to one core once built"
(cd "$root" && cargo bench --bench geotact --no-run)
(cd "$root" && ORTHOTACT_BENCH_OUT="$out" taskset -c 0 cargo bench --bench geotact -- geotact_step) | tee "$out/rust.log"
say "PyBullet side"
taskset -c 0 "$venv/bin/python" "$here/bench_geotact.py" "$out" | tee "$out/comparison.md"
