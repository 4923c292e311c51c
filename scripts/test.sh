#!/usr/bin/env bash
# Sets up what is missing (etcd, SUMO venv) and runs the whole test suite. The store
# tests start their own etcd on free loopback ports and stop it by pid; they fail (not
# skip) if etcd is missing.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
bash scripts/setup.sh
command -v etcd >/dev/null || { echo "etcd not installed: scripts/setup.sh failed" >&2; exit 1; }
cargo test --workspace --all-targets 2>&1
# The binary end to end over a real etcd: exits non-zero on a collision or overlap.
cargo run -q -p leaseway -- study --out target/ci-study >/dev/null
cargo run -q -p leaseway -- study --store memory --cars 12 --seed 3 --out target/ci-study-12 >/dev/null
echo "study runs: 2 passed, 0 failed"
