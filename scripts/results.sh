#!/usr/bin/env bash
# Reruns the EMG tables of docs/results.md from a clean store on this machine, so every figure
# there has a command. Each table is printed and kept in $OUT (default target/results/<date>).
#
#   scripts/results.sh            # every table as docs/results.md shows it (hours: ChatEMG dominates)
#   scripts/results.sh --quick    # one seed, two subjects, ChatEMG's session scenario only (minutes)
#
# Then the real recordings (../shared/data/myhand/2022, imported into a store of their own): MetaEMG
# and ChatEMG leaving one lab member out (--quick: MetaEMG, seed 1).
#
# The TANDEM tables have their own script (scripts/tandem_table.sh): their discriminators train
# for tens of minutes each.
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
root="$(dirname "$here")"
# shellcheck source=env.sh
source "$here/env.sh"
"$here/bootstrap.sh"
quick=0
[[ "${1:-}" == "--quick" ]] && quick=1
out="${OUT:-$root/target/results/$(date +%Y-%m-%d)}"
data="$(mktemp -d "${TMPDIR:-/tmp}/orthotact-results.XXXXXX")"
trap 'rm -rf "$data"' EXIT
mkdir -p "$out"
(cd "$root" && cargo build --release --quiet --bins)
bin="${CARGO_TARGET_DIR:-$root/target}/release/orthotact"
if ((quick)); then
    cohort="sim:S1,S4"
    seeds="1"
    scenarios_chatemg="session"
else
    cohort="sim"
    seeds="1,2,3"
    scenarios_chatemg="condition session subject"
fi
table() {
    local name="$1"
    shift
    echo "== $name: orthotact $*" >&2
    local start=$SECONDS
    "$bin" --data-dir "${store_dir:-$data}" "$@" | tee "$out/$name.txt"
    echo "($name: $((SECONDS - start)) s)" | tee -a "$out/$name.txt" >&2
}
table reciprocal experiment reciprocal --cohort "$cohort"
table semiemg experiment semiemg --cohort "$cohort" --seeds "$seeds"
table metaemg-session experiment metaemg --scenario session --cohort "$cohort"
table metaemg-subject experiment metaemg --scenario subject --cohort "$cohort"
if ((!quick)); then
    table semiemg-seeds10 experiment semiemg --cohort sim --seeds 1,2,3,4,5,6,7,8,9,10
    table semiemg-seeds10-drift --config-dir "$root/docs/contact-drift" experiment semiemg --cohort sim --seeds 1,2,3,4,5,6,7,8,9,10
    table metaemg-session-support25 experiment metaemg --scenario session --cohort sim --support-fraction 0.25
    table metaemg-session-seed2 experiment metaemg --scenario session --cohort sim --seed 2
    table metaemg-session-seed3 experiment metaemg --scenario session --cohort sim --seed 3
    table metaemg-session-pretrained experiment metaemg --scenario session --cohort sim --meta-init pretrained
    table metaemg-subject-pretrained experiment metaemg --scenario subject --cohort sim --meta-init pretrained
fi
for scenario in $scenarios_chatemg; do
    table "chatemg-$scenario" experiment chatemg --scenario "$scenario" --cohort "$cohort"
done
# The real recordings: the lab's 2022 files, one imported session per lab member, in a store of
# their own. They hold one visit each, so subject adaptation (leave one member out) is what they
# support (docs/real-data.md §3).
lab="$root/../shared/data/myhand/2022"
if [[ -d "$lab" ]]; then
    real="$data/real"
    for member in av dm jx ss; do
        "$bin" --data-dir "$real" import --format myhand --subject "$member" --tz UTC "$lab"/*/"${member}"_*.csv >&2
    done
    store() { store_dir="$real" table "$@"; }
    store metaemg-real-subject experiment metaemg --scenario subject --cohort store
    if ((!quick)); then
        store metaemg-real-subject-seed2 experiment metaemg --scenario subject --cohort store --seed 2
        store metaemg-real-subject-seed3 experiment metaemg --scenario subject --cohort store --seed 3
        store metaemg-real-subject-pretrained experiment metaemg --scenario subject --cohort store --meta-init pretrained
        store chatemg-real-subject experiment chatemg --scenario subject --cohort store
    fi
else
    echo "no $lab: the real-data tables are skipped" >&2
fi
echo "tables in $out" >&2
