#!/usr/bin/env bash
# The heuristic rows of TANDEM3D's table in one command. As in the thesis, each explorer gets its own
# PointNet++ discriminator, trained on that explorer's partial clouds (the edge-follower's on
# noise-free episodes, the others' at the real sensor's 0.1 % false contacts and 2 mm) unless its
# model file exists. Then random-walk, not-go-back, edge-follower and edge-ICP run at the thesis's
# two noise levels (0.025 % / 0.5 mm and 0.1 % / 2 mm) over the same seeded episodes, and the table
# is printed beside the paper's (docs/results.md).
#
#   scripts/tandem3d_table.sh                  # 200 episodes per row; 4-8 min per PointNet++
#   EPISODES=20 scripts/tandem3d_table.sh      # a quick look
#   METHODS="edge-icp" scripts/tandem3d_table.sh
#
# DATA (default target/tandem3d-table) holds the runs and the networks
# ($DATA/trials/models/pointnet-<explorer>.json); PN_ARGS replaces the collection and training budget
# given to `trials train-discriminator --task tandem3d` (default: 2000 episodes of 20 clouds, up to
# 2000 actions, 20 epochs, the budget of the rows in docs/results.md).
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
root="$(dirname "$here")"
# shellcheck source=env.sh
source "$here/env.sh"
"$here/bootstrap.sh"
episodes="${EPISODES:-200}"
data="${DATA:-$root/target/tandem3d-table}"
methods="${METHODS:-random-walk not-go-back edge-follower edge-icp}"
budget="${PN_ARGS:---episodes 2000 --per-episode 20 --max-actions 2000 --epochs 20}"
(cd "$root" && cargo build --release --quiet --bins)
bin="${CARGO_TARGET_DIR:-$root/target}/release/orthotact"
# The explorer whose clouds a method's network is trained on. Info-gain explores by asking a trained
# network, so it cannot collect its own: it is given not-go-back's. Edge-ICP judges by ICP and
# needs none.
explorer_of() {
    case "$1" in
        info-gain) echo not-go-back ;;
        *) echo "$1" ;;
    esac
}
discriminator_for() {
    local explorer noise net
    [[ "$1" == edge-icp ]] && return 0
    explorer="$(explorer_of "$1")"
    net="$data/trials/models/pointnet-$explorer.json"
    noise=0.001
    [[ "$explorer" == edge-follower ]] && noise=0
    if [[ ! -f "$net" ]]; then
        # shellcheck disable=SC2086 # budget is a list of words
        "$bin" --data-dir "$data" trials train-discriminator --task tandem3d --explorers "$explorer" \
            --noise "$noise" $budget --out "$net" >&2
    fi
    echo "--discriminator"
    echo "$net"
}
runs=()
for noise in 0.00025 0.001; do
    for method in $methods; do
        mapfile -t judge < <(discriminator_for "$method")
        out="$("$bin" --data-dir "$data" trials run --task tandem3d --method "$method" --noise "$noise" \
            --episodes "$episodes" --seed 10 "${judge[@]}")"
        printf '%s\n' "$out" >&2
        runs+=("${out##*stored in }")
    done
done
"$bin" --data-dir "$data" trials table "${runs[@]}"
