#!/usr/bin/env bash
# The heuristic rows of TANDEM's table in one command: trains the CNN discriminator (unless the
# model file exists), runs random-walk, not-go-back, edge-follower and edge-ICP at 0.1 % and 0.5 %
# noise over the same seeded episodes, and prints the table beside the paper's (docs/results.md).
#
#   scripts/tandem_table.sh                    # 1000 episodes per row
#   EPISODES=100 scripts/tandem_table.sh       # a quick look
#
# DATA (default target/tandem-table) holds the runs; CNN (default $DATA/trials/models/cnn-small.json)
# the discriminator; CNN_ARGS is passed to `trials train-discriminator` when it is trained here.
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
root="$(dirname "$here")"
# shellcheck source=env.sh
source "$here/env.sh"
"$here/bootstrap.sh"
episodes="${EPISODES:-1000}"
data="${DATA:-$root/target/tandem-table}"
cnn="${CNN:-$data/trials/models/cnn-small.json}"
methods="${METHODS:-random-walk not-go-back edge-follower edge-icp}"
(cd "$root" && cargo build --release --quiet --bin orthotact)
bin="${CARGO_TARGET_DIR:-$root/target}/release/orthotact"
if [[ ! -f "$cnn" ]]; then
    # shellcheck disable=SC2086 # CNN_ARGS is a list of words
    "$bin" --data-dir "$data" trials train-discriminator --out "$cnn" ${CNN_ARGS:-}
fi
runs=()
for noise in 0.001 0.005; do
    for method in $methods; do
        out="$("$bin" --data-dir "$data" trials run --method "$method" --noise "$noise" --episodes "$episodes" \
            --seed 10 --discriminator "$cnn")"
        printf '%s\n' "$out" >&2
        runs+=("${out##*stored in }")
    done
done
"$bin" --data-dir "$data" trials table "${runs[@]}"
