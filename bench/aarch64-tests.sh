#!/usr/bin/env bash
# Run the SIMD and BRDF tests on aarch64 (scalar and NEON backends) under qemu-user, from an
# x86_64 machine. Needs: rustup target add aarch64-unknown-linux-gnu; apt-get install
# gcc-aarch64-linux-gnu qemu-user. The exhaustive acos sweep is skipped (hours under emulation);
# the strided sweep at every level still runs.
set -euo pipefail
cd "$(dirname "$0")/.."
export CARGO_TARGET_AARCH64_UNKNOWN_LINUX_GNU_LINKER=aarch64-linux-gnu-gcc
export CARGO_TARGET_AARCH64_UNKNOWN_LINUX_GNU_RUNNER="qemu-aarch64 -L /usr/aarch64-linux-gnu"
cargo test --target aarch64-unknown-linux-gnu -p gonio-simd -p gonio-brdf -- --skip exhaustive "$@"
