#!/usr/bin/env bash
# Reruns GEOTACT's tables of docs/results.md from a clean store on this machine: the force
# filter's calibration and the bed trade table, A2G and A2G-push in both beds, the tabletop-only
# policy (1M tabletop steps), GEOTACT's curriculum (that policy fine-tuned in the CPU bed) and
# granular-only (the same bed budget from scratch), each evaluated over 100 episodes.
#
#   scripts/geotact_table.sh           # about 1 h 15 min on 2 cores (the trainings dominate)
#   scripts/geotact_table.sh --quick   # 20k tabletop steps, 1k bed steps, 20 episodes (11 min)
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
root="$(dirname "$here")"
# shellcheck source=env.sh
source "$here/env.sh"
"$here/bootstrap.sh"
quick=0
[[ "${1:-}" == "--quick" ]] && quick=1
tabletop_steps=1000000 bed_steps=16384 episodes=100
if ((quick)); then tabletop_steps=20000 bed_steps=1024 episodes=20; fi
out="${OUT:-$root/target/geotact-table/$(date +%F)}"
data="$out/data"
mkdir -p "$out"
(cd "$root" && cargo build --release --bin orthotact)
o() { "$root/target/release/orthotact" --data-dir "$data" "$@"; }

o trials calibrate-geotact --bed tabletop,cpu,paper | tee "$out/calibration.md"
o trials calibrate-geotact --grain-mm 30,20,17,14 --dt-ms 16.7,8.3 | tee "$out/trade.md"
for bed in tabletop cpu; do
  for m in a2g a2g-push; do
    o trials run --task geotact --method "$m" --bed "$bed" --episodes "$episodes" --seed 10
  done
done
o trials train-geotact --variant tabletop-only --tabletop-steps "$tabletop_steps" --envs 16 --out "$out/tabletop-only"
for bed in tabletop cpu; do
  o trials run --task geotact --method tabletop-only --policy "$out/tabletop-only" --bed "$bed" --episodes "$episodes" --seed 10
done
# The curriculum's second stage, and the same bed budget from scratch, one on each core.
taskset -c 0 "$root/target/release/orthotact" --data-dir "$data" trials train-geotact --variant granular-only \
  --bed cpu --granular-steps "$bed_steps" --envs 16 --init "$out/tabletop-only" --out "$out/geotact" &
taskset -c 1 "$root/target/release/orthotact" --data-dir "$data" trials train-geotact --variant granular-only \
  --bed cpu --granular-steps "$bed_steps" --envs 16 --out "$out/granular-only" &
wait
o trials run --task geotact --method geotact --policy "$out/geotact" --bed cpu --episodes "$episodes" --seed 10
o trials run --task geotact --method granular-only --policy "$out/granular-only" --bed cpu --episodes "$episodes" --seed 10
o trials table | tee "$out/table.md"
