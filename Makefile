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

# --all-targets also runs each benchmark once (criterion's test mode) so they cannot rot.
test: bootstrap
	@$(ENV) cargo fmt --all --check
	@python3 scripts/module_graph.py
	@python3 scripts/size_limits.py
	@$(ENV) cargo test --workspace --all-targets
	@$(ENV) cargo test --workspace --doc
	@$(ENV) cargo clippy --workspace --all-targets --quiet -- -D warnings

build: bootstrap
	@$(ENV) cargo build --release --bins

bench: bootstrap
	@$(ENV) cargo bench --bench session_writer --bench bgapi --bench myo_driver --bench intent --bench chatemg --bench tandem --bench estop --bench geotact
