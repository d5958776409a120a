#!/usr/bin/env bash
# The Python package's tests: build it from this checkout (`pip install ./python[test]`) into a
# fresh virtualenv under target/, and run its pytest suite (which runs the CLI that
# `cargo test --workspace` built, to compare with it). Needs python3 with venv and pip, and PyPI
# for maturin, numpy, pytest and Dask.
set -euo pipefail
cd "$(dirname "$0")/.."
venv=target/python-venv
python3 -m venv --clear "$venv"
"$venv/bin/python" -m pip install -q --disable-pip-version-check './python[test]'
GONIO_BIN="$PWD/target/debug/gonio" "$venv/bin/python" -m pytest -rs python/tests
