#!/usr/bin/env bash
# What CI does, plus clippy: run before pushing.
set -euo pipefail
cd "$(dirname "$0")/.."
cargo fmt --all -- --check
cargo clippy --release --all-targets -- -D warnings
bash .ci/run
