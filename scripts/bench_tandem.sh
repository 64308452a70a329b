#!/usr/bin/env bash
# TANDEM's 2D and 3D worlds: orthotact's (parry2d, parry3d) against the same environments written with PyBullet
# (from PyPI, as the paper's code did), one core each, in one run (docs/benchmarks.md, "Tactile").
#
#   scripts/bench_tandem.sh     # about 2 minutes after the first (PyBullet wheel download, ~100 MB)
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
root="$(dirname "$here")"
system_python="$(command -v python3 || true)"
# shellcheck source=env.sh
source "$here/env.sh"
say() { printf 'bench_tandem: %s\n' "$*" >&2; }
"$here/bootstrap.sh"

# shellcheck source=bench_venv.sh
source "$here/bench_venv.sh"
venv="$ORTHOTACT_CACHE/bench-pybullet-venv"
bench_venv "$venv" "pybullet==3.2.7 numpy" "import pybullet" --only-binary :all:

out="${ORTHOTACT_BENCH_OUT:-$root/target/bench-tandem}"
mkdir -p "$out"
out="$(cd "$out" && pwd)"
say "orthotact side: cargo bench --bench tandem (release), pinned to one core once built"
(cd "$root" && cargo bench --bench tandem --no-run)
(cd "$root" && ORTHOTACT_BENCH_OUT="$out" taskset -c 0 cargo bench --bench tandem -- 'tandem[23]d_step') | tee "$out/rust.log"
say "PyBullet side"
taskset -c 0 "$venv/bin/python" "$here/bench_tandem.py" "$out" | tee "$out/comparison.md"
say "TANDEM3D, PyBullet side"
taskset -c 0 "$venv/bin/python" "$here/bench_tandem3d.py" "$out" | tee "$out/comparison3d.md"
