#!/usr/bin/env bash
# Sets up what is missing (etcd, SUMO venv), builds leaseway, and runs the main job:
# the paper's first experiment (two connected cars, orthogonal approaches) under the
# lock, the single-block lease and the grid lease, with the lease table in a real etcd
# that leaseway starts and stops itself. Extra arguments go to `leaseway study`.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")"
bash scripts/setup.sh
cargo build --release -q -p leaseway
exec ./target/release/leaseway study --out out/study "$@"
