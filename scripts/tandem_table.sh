#!/usr/bin/env bash
# The heuristic rows of TANDEM's table in one command. As in the thesis, each explorer gets its own
# CNN discriminator, trained on that explorer's grids (the edge-follower's on noise-free episodes,
# the others' at 0.5 %) unless its model file exists. Then random-walk, not-go-back, edge-follower
# (the paper's), edge-follower-seek (ours) and edge-ICP run at 0.1 % and 0.5 % noise over the same
# seeded episodes, and the table is printed beside the paper's (docs/results.md).
#
#   scripts/tandem_table.sh                    # 1000 episodes per row; 10-25 min per CNN
#   EPISODES=100 scripts/tandem_table.sh       # a quick look
#   THREADS=2 scripts/tandem_table.sh          # libtorch threads per run: 2 gain ~30 % on an idle machine
#
# DATA (default target/tandem-table) holds the runs and the CNNs ($DATA/trials/models/cnn-<explorer>.json);
# CNN_ARGS is passed to `trials train-discriminator` when one is trained here.
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
root="$(dirname "$here")"
# shellcheck source=env.sh
source "$here/env.sh"
"$here/bootstrap.sh"
episodes="${EPISODES:-1000}"
data="${DATA:-$root/target/tandem-table}"
methods="${METHODS:-random-walk not-go-back edge-follower edge-follower-seek edge-icp}"
(cd "$root" && cargo build --release --quiet --bins)
bin="${CARGO_TARGET_DIR:-$root/target}/release/orthotact"
# The explorer whose grids a method's CNN is trained on. Edge-ICP uses ICP, not a CNN: it is given
# the edge-follower's, which it ignores. Our edge-follower-seek (not a thesis method) shares the
# paper follower's noise-free CNN: their grids differ only after a lap that revealed nothing.
explorer_of() {
    case "$1" in
        edge-icp | edge-follower-seek) echo edge-follower ;;
        *) echo "$1" ;;
    esac
}
cnn_for() {
    local explorer noise cnn
    explorer="$(explorer_of "$1")"
    cnn="$data/trials/models/cnn-$explorer.json"
    noise=0.005
    [[ "$explorer" == edge-follower ]] && noise=0
    if [[ ! -f "$cnn" ]]; then
        # shellcheck disable=SC2086 # CNN_ARGS is a list of words
        "$bin" --data-dir "$data" trials train-discriminator --explorers "$explorer" --noise "$noise" \
            --out "$cnn" ${CNN_ARGS:-} >&2
    fi
    echo "$cnn"
}
runs=()
for noise in 0.001 0.005; do
    for method in $methods; do
        out="$("$bin" --data-dir "$data" trials run --method "$method" --noise "$noise" --episodes "$episodes" \
            --seed 10 --threads "${THREADS:-1}" --discriminator "$(cnn_for "$method")")"
        printf '%s\n' "$out" >&2
        runs+=("${out##*stored in }")
    done
done
"$bin" --data-dir "$data" trials table "${runs[@]}"
