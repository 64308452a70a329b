#!/usr/bin/env bash
# Installs what orthotact needs to build and test; idempotent and quick when all is present.
#  - libtorch 2.13.0, from the torch==2.13.0 Python wheel, into a venv in the cache folder
#  - socat (serial tests on pseudo-terminals), munge and slurm-wlm (the sweep's test on a real
#    one-node Slurm), through apt when missing
#  - the toolchain's clippy and rustfmt components, through rustup when missing
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
# shellcheck source=env.sh
source "$here/env.sh"

say() { printf 'bootstrap: %s\n' "$*" >&2; }

command -v cargo >/dev/null || { say "cargo not found: install the Rust toolchain (rustup) first"; exit 1; }
# make test lints with clippy-driver (the test build's wrapper) and checks the format with rustfmt.
if command -v rustup >/dev/null; then
    for pair in clippy:clippy-driver rustfmt:rustfmt; do
        component=${pair%%:*} tool=${pair##*:}
        if ! rustup which "$tool" >/dev/null 2>&1; then
            say "adding the Rust component $component"
            rustup component add "$component" >/dev/null
        fi
    done
fi

marker="$TORCH_VENV/.orthotact-ready"
if [[ ! -f "$marker" ]]; then
    command -v python3 >/dev/null || { say "python3 not found: it is needed to install the torch wheel"; exit 1; }
    say "installing torch==$TORCH_VERSION into $TORCH_VENV (about 4.7 GB, a minute or two)"
    mkdir -p "$ORTHOTACT_CACHE"
    # A half-finished earlier attempt (no marker) is replaced, never reused.
    rm -rf "$TORCH_VENV"
    python3 -m venv "$TORCH_VENV"
    "$TORCH_VENV/bin/pip" install --no-input --disable-pip-version-check --quiet "torch==$TORCH_VERSION"
    "$TORCH_VENV/bin/python" -c "import torch, sys; sys.exit(0 if torch.__version__.startswith('$TORCH_VERSION') else 1)"
    touch "$marker"
    say "torch $TORCH_VERSION ready"
fi

# Each tool and the Debian package that has it: socat for the serial tests, munge and slurm-wlm
# for the sweep's test on a real one-node Slurm (scripts/slurm_local.sh).
missing=()
for pair in socat:socat munged:munge slurmctld:slurm-wlm; do
    command -v "${pair%%:*}" >/dev/null || missing+=("${pair#*:}")
done
if ((${#missing[@]})); then
    if [[ $(id -u) -eq 0 ]]; then
        say "installing ${missing[*]} with apt-get"
        apt-get update -qq >/dev/null
        DEBIAN_FRONTEND=noninteractive apt-get install -y -qq "${missing[@]}" >/dev/null
    else
        say "missing ${missing[*]}: install with 'sudo apt-get install ${missing[*]}'"
        exit 1
    fi
fi
