# Sourced by the side-by-side benchmark scripts: a Python venv of their own under
# $ORTHOTACT_CACHE, made once and remade whenever its requirements change.
#
#   bench_venv VENV "REQUIREMENTS" "IMPORT CHECK" [PIP OPTIONS...]
#
# Needs `system_python` (python3 found before env.sh put the torch venv first on PATH) and `say`.
bench_venv() {
    local venv="$1" requirements="$2" check="$3"
    shift 3
    local marker="$venv/.orthotact-ready"
    if [[ -f "$marker" && "$(cat "$marker")" == "$requirements" ]]; then
        return 0
    fi
    [[ -n "${system_python:-}" ]] || { say "python3 not found: it is needed for the Python side"; exit 1; }
    say "installing $requirements into $venv (a few minutes the first time)"
    mkdir -p "$(dirname "$venv")"
    # A half-finished or outdated venv (no or another marker) is replaced, never reused.
    rm -rf "$venv"
    "$system_python" -m venv "$venv"
    # shellcheck disable=SC2086 # one word per requirement
    "$venv/bin/pip" install --no-input --disable-pip-version-check --quiet "$@" $requirements
    "$venv/bin/python" -c "$check" >/dev/null
    printf '%s' "$requirements" >"$marker"
    say "venv ready"
}
