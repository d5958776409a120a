#!/usr/bin/env bash
# Every test of the repository: the Rust workspace (`cargo test --workspace`), then the Python
# package built from this checkout (`pip install ./python[test]`) into a fresh virtualenv under
# target/, and its pytest suite (which runs the CLI that cargo just built, to compare with it).
# Needs python3 with venv and pip, and PyPI for maturin, numpy and pytest.
set -euo pipefail
cd "$(dirname "$0")"
cargo test --workspace
venv=target/python-venv
python3 -m venv --clear "$venv"
"$venv/bin/python" -m pip install -q --disable-pip-version-check './python[test]'
GONIO_BIN="$PWD/target/debug/gonio" "$venv/bin/python" -m pytest -rs python/tests
