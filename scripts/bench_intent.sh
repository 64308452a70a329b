#!/usr/bin/env bash
# orthotact's intent inference side by side with LibEMG + scikit-learn, on one simulated 90-minute
# recording: `cargo bench --bench intent` (release) writes the data and its timings, then
# scripts/compare_libemg.py times LibEMG and scikit-learn on the same data, checks both compute
# the same numbers and prints the table (docs/benchmarks.md, "Intent inference").
#
#   scripts/bench_intent.sh            # about 10 minutes on 2 cores, most of it the full feature set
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

# libemg pinned: the agreement check depends on its feature definitions.
requirements="libemg==2.0.3 scikit-learn"
venv="$ORTHOTACT_CACHE/bench-venv"
marker="$venv/.orthotact-ready"
if [[ ! -f "$marker" || "$(cat "$marker")" != "$requirements" ]]; then
    [[ -n "$system_python" ]] || { say "python3 not found: it is needed for the LibEMG side"; exit 1; }
    say "installing $requirements into $venv (about 1 GB, a few minutes)"
    mkdir -p "$ORTHOTACT_CACHE"
    # A half-finished or outdated venv (no or another marker) is replaced, never reused.
    rm -rf "$venv"
    "$system_python" -m venv "$venv"
    # shellcheck disable=SC2086 # one word per requirement
    "$venv/bin/pip" install --no-input --disable-pip-version-check --quiet $requirements
    "$venv/bin/python" -c "import libemg.feature_extractor, sklearn" >/dev/null
    printf '%s' "$requirements" >"$marker"
    say "venv ready"
fi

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
