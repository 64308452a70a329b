#!/usr/bin/env bash
# Trains each learnt tactile method for a few thousand steps on the CPU and on CUDA, from the same
# seed, and checks their learning curves agree: TANDEM's and TANDEM3D's co-training and GEOTACT's
# tabletop policy. The rollouts sample actions from the policy, so float differences between the
# devices change trajectories after a while; the check compares the curves' means (policy loss,
# entropy, success) within a tolerance rather than bit for bit, and prints both devices' steps/s.
#
#   scripts/gpu_check.sh                 # 2048 steps each (STEPS), cuda:0 (DEVICE), 25 % (TOLERANCE)
#   DEVICE=cuda:1 STEPS=4096 scripts/gpu_check.sh
#
# Exits 2 when libtorch sees no GPU here (the message says why), 1 when a curve disagrees.
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
root="$(dirname "$here")"
# shellcheck source=env.sh
source "$here/env.sh"
"$here/bootstrap.sh"
steps="${STEPS:-2048}"
device="${DEVICE:-cuda:0}"
tolerance="${TOLERANCE:-0.25}"
out="${OUT:-$root/target/gpu-check}"
(cd "$root" && cargo build --release --quiet --bins)
bin="${CARGO_TARGET_DIR:-$root/target}/release/orthotact"
rm -rf "$out"
mkdir -p "$out"
# The GPU first: without one there is nothing to compare.
if ! "$bin" --device "$device" --data-dir "$out/probe" protocols list >/dev/null 2>"$out/probe.err"; then
    cat "$out/probe.err" >&2
    exit 2
fi

train() { # name device args...
    local name="$1" dev="$2"
    shift 2
    local start end
    start=$(date +%s.%N)
    "$bin" --device "$dev" --data-dir "$out/data-$dev" "$@" --seed 1 --out "$out/$name-$dev" >"$out/$name-$dev.log" 2>&1
    end=$(date +%s.%N)
    echo "$name on $dev: $(awk -v s="$start" -v e="$end" -v n="$steps" 'BEGIN { printf "%.0f steps/s", n / (e - s) }')"
}

compare() { # name
    python3 - "$out/$1-cpu/curve.csv" "$out/$1-$device/curve.csv" "$tolerance" "$1" <<'EOF'
import csv, sys
cpu, gpu, tol, name = sys.argv[1], sys.argv[2], float(sys.argv[3]), sys.argv[4]
def means(path):
    rows = list(csv.DictReader(open(path)))
    if not rows:
        sys.exit(f"{name}: {path} has no curve rows")
    return {k: sum(float(r[k]) for r in rows) / len(rows) for k in ("policy_loss", "entropy", "success")}
a, b = means(cpu), means(gpu)
bad = []
for k in a:
    scale = max(abs(a[k]), abs(b[k]), 0.05)
    ok = abs(a[k] - b[k]) <= tol * scale
    print(f"  {name} {k}: cpu {a[k]:.4f}, gpu {b[k]:.4f} {'ok' if ok else 'DIFFERS'}")
    if not ok:
        bad.append(k)
sys.exit(1 if bad else 0)
EOF
}

status=0
for dev in cpu "$device"; do
    train tandem "$dev" trials train-tandem --task tandem --config small --steps "$steps"
    train tandem3d "$dev" trials train-tandem --task tandem3d --config small --steps "$steps"
    train geotact "$dev" trials train-geotact --variant tabletop-only --tabletop-steps "$steps"
done
for name in tandem tandem3d geotact; do
    compare "$name" || status=1
done
exit "$status"
