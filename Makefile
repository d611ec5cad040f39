# `make test` is the whole check: install with the test extras, lint, then every Rust and Python test.
PY ?= python3

.PHONY: test install lint test-rust test-python bench bench-python

test: install lint test-rust test-python

install:
	$(PY) -m pip install --quiet '.[test]'

lint:
	cargo fmt --all --check
	cargo clippy --workspace --all-targets -- -D warnings
	$(PY) -m ruff check python tests benches examples
	$(PY) -m ruff format --check python tests benches examples
	$(PY) -m mypy.stubtest origami._core

# The bindings crate links libpython, so its behaviour is tested through pytest instead.
test-rust:
	cargo test -p origami_core

test-python:
	$(PY) -m pytest

bench:
	cargo bench -p origami_core

bench-python:
	$(PY) -m pip install --quiet '.[bench]'
	$(PY) benches/bench_kinematics.py
	$(PY) benches/bench_filter.py
	$(PY) benches/bench_reconstruct.py
	$(PY) benches/bench_segment.py
