#!/usr/bin/env bash
# A fresh clone's `make test` with nothing cached, as docs/benchmarks.md measures it: a clone of
# this checkout's HEAD, a fresh cache folder (bootstrap downloads the torch wheel again, 4.7 GB)
# and a fresh CARGO_HOME (every crate downloaded again). Needs about 10 GB of disk; prints the
# total and the folder to remove after.
set -euo pipefail
repo="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
work="$(mktemp -d "${TMPDIR:-/tmp}/orthotact-cold.XXXXXX")"
git clone -q "$repo" "$work/main"
# The tests read the shared recordings beside the clone, as beside this checkout.
[[ -d "$repo/../shared" ]] && ln -s "$(cd "$repo/../shared" && pwd)" "$work/shared"
export XDG_CACHE_HOME="$work/cache" CARGO_HOME="$work/cargo" PATH="$HOME/.cargo/bin:$PATH"
unset CARGO_TARGET_DIR
cd "$work/main"
start=$(date +%s)
bash .ci/run
echo "cold make test: $(($(date +%s) - start)) s"
echo "remove $work when done"
