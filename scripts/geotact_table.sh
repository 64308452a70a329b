#!/usr/bin/env bash
# Reruns GEOTACT's rows of docs/results.md from a clean store on this machine, in the thesis's
# world (its objects, the training noise; "The heuristics by the thesis's rules"): the force filter's calibration and the bed trade table; A2G
# and A2G-push on the table and in the CPU bed (100 episodes) and in the paper's bed (50); the
# tabletop-only policy (10^6 tabletop steps; 100 episodes on the table and in the CPU bed);
# GEOTACT's curriculum (that policy fine-tuned 8,704 steps in the CPU bed) and granular-only (the
# same bed budget from scratch), 50 episodes each.
#
#   scripts/geotact_table.sh           # about 3 h on 2 cores (the bed's trainings and the paper bed)
#   scripts/geotact_table.sh --quick   # 20k tabletop steps, 1k bed steps, 20 / 10 episodes
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
root="$(dirname "$here")"
# shellcheck source=env.sh
source "$here/env.sh"
"$here/bootstrap.sh"
quick=0
[[ "${1:-}" == "--quick" ]] && quick=1
tabletop_steps=1000000 bed_steps=8704 episodes=100 bed_episodes=50
if ((quick)); then tabletop_steps=20000 bed_steps=1024 episodes=20 bed_episodes=10; fi
out="${OUT:-$root/target/geotact-table/$(date +%F)}"
data="$out/data"
mkdir -p "$out"
(cd "$root" && cargo build --release --bins)
bin="${CARGO_TARGET_DIR:-$root/target}/release/orthotact"
o() { "$bin" --data-dir "$data" "$@"; }

o trials calibrate-geotact --bed tabletop,cpu,paper | tee "$out/calibration.md"
o trials calibrate-geotact --grain-mm 30,20,17,14 --dt-ms 16.7,8.3 | tee "$out/trade.md"
for bed in tabletop cpu; do
  for m in a2g a2g-push; do
    o trials run --task geotact --method "$m" --bed "$bed" --episodes "$episodes" --seed 10
  done
done
for m in a2g a2g-push; do
  o trials run --task geotact --method "$m" --bed paper --episodes "$bed_episodes" --seed 10
done
o trials train-geotact --variant tabletop-only --tabletop-steps "$tabletop_steps" --envs 16 --out "$out/tabletop-only"
for bed in tabletop cpu; do
  o trials run --task geotact --method tabletop-only --policy "$out/tabletop-only" --bed "$bed" --episodes "$episodes" --seed 10
done
# The curriculum's second stage, and the same bed budget from scratch, one on each core.
taskset -c 0 "$bin" --data-dir "$data" trials train-geotact --variant granular-only \
  --bed cpu --granular-steps "$bed_steps" --envs 16 --init "$out/tabletop-only" --out "$out/geotact" &
taskset -c 1 "$bin" --data-dir "$data" trials train-geotact --variant granular-only \
  --bed cpu --granular-steps "$bed_steps" --envs 16 --out "$out/granular-only" &
wait
o trials run --task geotact --method geotact --policy "$out/geotact" --bed cpu --episodes "$bed_episodes" --seed 10
o trials run --task geotact --method granular-only --policy "$out/granular-only" --bed cpu --episodes "$bed_episodes" --seed 10
o trials table | tee "$out/table.md"
