# The README's two set-up commands: `make run` and `make test`.
SHELL := /bin/bash
ENV := source scripts/env.sh &&

.PHONY: run test build bench bootstrap clean-cache

bootstrap:
	@scripts/bootstrap.sh

# Both binaries: `orthotact` hands the console and every command that loads a model to
# `orthotact-full`, which must be as new as it.
run: bootstrap
	@$(ENV) cargo build --quiet --bins && cargo run --quiet --bin orthotact -- $(ARGS)

# Clippy lints the workspace's crates while they compile for the tests: clippy-driver is
# cargo's workspace wrapper, as under `cargo clippy` itself, with its lints denied. A separate
# `cargo clippy` would type-check every dependency a second time (113 s of a cold make test).
# `make run` builds without it (a newer toolchain's new lint must not stop the console), so the
# first `make run` after a `make test`, and back, compiles our crates again (56 s here).
# Found when the recipe runs, after bootstrap has added the component if it was missing.
CLIPPY_DRIVER = $(shell rustup which clippy-driver 2>/dev/null || command -v clippy-driver)
LINTED = RUSTC_WORKSPACE_WRAPPER="$(CLIPPY_DRIVER)" CLIPPY_ARGS="-D__CLIPPY_HACKERY__warnings"

# --all-targets also runs each benchmark once (criterion's test mode) so they cannot rot.
test: bootstrap
	@test -n "$(CLIPPY_DRIVER)" || { echo "make test: clippy-driver not found (rustup component add clippy)" >&2; exit 1; }
	@$(ENV) cargo fmt --all --check
	@python3 scripts/module_graph.py
	@python3 scripts/size_limits.py
	@$(ENV) $(LINTED) cargo test --workspace --all-targets
	@$(ENV) $(LINTED) cargo test --workspace --doc

build: bootstrap
	@$(ENV) cargo build --release --bins

bench: bootstrap
	@$(ENV) cargo bench --bench session_writer --bench bgapi --bench myo_driver --bench intent --bench chatemg --bench tandem --bench estop --bench geotact
