#!/usr/bin/env bash
# Sets up what is missing (etcd, protoc, the SUMO 1.28 virtualenv), builds leaseway with
# libsumo, and runs the main job: the city-60 scenario (a dense city crossroads, about 60
# cars approaching, 20% non-V2V, pedestrians) co-simulated with SUMO, the lease table in
# a real etcd that leaseway starts and stops itself. Prints the summary table; outputs
# (report.json, tripinfo.xml, collisions.xml) in out/city-60. Extra arguments go to
# `leaseway run` (e.g. --duration 120, --backend traci, --store memory).
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")"
bash scripts/setup.sh
cargo build --release -q -p leaseway --features libsumo
exec ./target/release/leaseway run scenarios/city-60.toml --out out/city-60 "$@"
