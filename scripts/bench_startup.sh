#!/usr/bin/env bash
# Start-up of the command line (docs/benchmarks.md): the best of N runs of each command of the
# light binary and of the full one, on an empty data folder, release build; and their peak RSS.
#   scripts/bench_startup.sh [RUNS]   # default 7
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
runs="${1:-7}"
(cd "$root" && source scripts/env.sh && cargo build --release --quiet --bins)
bin="${CARGO_TARGET_DIR:-$root/target}/release"
data="$(mktemp -d)"
trap 'rm -rf "$data"' EXIT
best() { # best wall time in ms of "$@" over $runs runs
  local best=999999 s e t
  for _ in $(seq "$runs"); do
    s=$(date +%s%N); "$@" >/dev/null 2>&1 || true; e=$(date +%s%N)
    t=$(( (e - s) / 1000 )); (( t < best )) && best=$t
  done
  printf '%d.%d ms' $((best / 1000)) $(((best % 1000) / 100))
}
for cmd in "--version" "protocols list" "sessions list" "profiles list" "evaluate --help"; do
  # shellcheck disable=SC2086
  printf '%-18s orthotact %-10s orthotact-full %s\n' "$cmd" "$(best "$bin/orthotact" --data-dir "$data" $cmd)" \
    "$(best "$bin/orthotact-full" --data-dir "$data" $cmd)"
done
for b in orthotact orthotact-full; do
  /usr/bin/time -f "$b protocols list: %M KB max RSS" "$bin/$b" --data-dir "$data" protocols list >/dev/null
done
