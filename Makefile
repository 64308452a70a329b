# The README's two set-up commands: `make run` and `make test`.
SHELL := /bin/bash
ENV := source scripts/env.sh &&

.PHONY: run test build bench bootstrap clean-cache

bootstrap:
	@scripts/bootstrap.sh

run: bootstrap
	@$(ENV) cargo run --quiet --bin orthotact -- $(ARGS)

# --all-targets also runs each benchmark once (criterion's test mode) so they cannot rot.
test: bootstrap
	@$(ENV) cargo fmt --all --check
	@python3 scripts/module_graph.py
	@$(ENV) cargo test --workspace --all-targets
	@$(ENV) cargo test --workspace --doc
	@$(ENV) cargo clippy --workspace --all-targets --quiet -- -D warnings

build: bootstrap
	@$(ENV) cargo build --release --bin orthotact

bench: bootstrap
	@$(ENV) cargo bench --bench session_writer --bench bgapi --bench myo_driver --bench intent --bench chatemg --bench tandem --bench estop --bench geotact
