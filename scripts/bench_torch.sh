#!/usr/bin/env bash
# orthotact's neural models (tch) beside the identical architectures in PyTorch, one thread each.
# Uses the torch wheel that bootstrap.sh installed for libtorch, so nothing else is downloaded.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/bootstrap.sh
source scripts/env.sh
OUT="${CARGO_TARGET_DIR:-target}/bench-torch"
mkdir -p "$OUT"
ORTHOTACT_BENCH_OUT="$OUT" cargo bench --bench chatemg -- --warm-up-time 1 --measurement-time 2
"$TORCH_VENV/bin/python" scripts/bench_torch.py "$OUT"
