#!/usr/bin/env bash
# orthotact's intent inference side by side with LibEMG + scikit-learn, on one simulated 90-minute
# recording: `cargo bench --bench intent` (release) writes the data and its timings, then
# scripts/compare_libemg.py times LibEMG and scikit-learn on the same data, checks both compute
# the same numbers and prints the table (docs/benchmarks.md, "Intent inference").
#
#   scripts/bench_intent.sh            # about 10 minutes on 2 cores; LibEMG's stride-1 part needs ~21 GB
#
# The Python side lives in a venv of its own, made once: $ORTHOTACT_CACHE/bench-venv.
# ORTHOTACT_BENCH_OUT (default target/bench-intent) is where the data and results go;
# ORTHOTACT_BENCH_MINUTES shortens the recording for a quick look.
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
root="$(dirname "$here")"
# The system's python3, before env.sh puts the torch venv first on PATH.
system_python="$(command -v python3 || true)"
# shellcheck source=env.sh
source "$here/env.sh"

say() { printf 'bench_intent: %s\n' "$*" >&2; }

"$here/bootstrap.sh"

# shellcheck source=bench_venv.sh
source "$here/bench_venv.sh"
# libemg pinned: the agreement check depends on its feature definitions.
venv="$ORTHOTACT_CACHE/bench-venv"
bench_venv "$venv" "libemg==2.0.3 scikit-learn" "import libemg.feature_extractor, sklearn"

out="${ORTHOTACT_BENCH_OUT:-$root/target/bench-intent}"
mkdir -p "$out"
out="$(cd "$out" && pwd)"
rm -f "$out"/rust_* "$out"/python_intent.json "$out"/recording.csv

say "orthotact side: cargo bench --bench intent (release), writing to $out"
# Only the live-pipeline criterion benches: the side-by-side part times everything else.
(cd "$root" && ORTHOTACT_BENCH_OUT="$out" cargo bench --bench intent -- intent_live) | tee "$out/rust.log"

say "LibEMG + scikit-learn side"
cd "$root"
PYGAME_HIDE_SUPPORT_PROMPT=1 "$venv/bin/python" "$here/compare_libemg.py" --data "$out" --rustc "$(rustc --version)" \
    | tee "$out/comparison.md"
