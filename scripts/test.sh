#!/usr/bin/env bash
# Sets up what is missing (etcd, SUMO venv, the detector model) and runs the whole test suite, libsumo
# included. Tests start their own etcd (free loopback ports, stopped by pid) and SUMO
# (from .venv); they fail, not skip, when either is missing.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
bash scripts/setup.sh
command -v etcd >/dev/null || { echo "etcd not installed: scripts/setup.sh failed" >&2; exit 1; }
[ -x .cache/etcd-3.5/usr/bin/etcd ] || { echo "etcd 3.5 not in .cache: scripts/etcd35.sh failed" >&2; exit 1; }
[ -x .venv/bin/sumo ] || { echo "SUMO not in .venv: scripts/setup.sh failed" >&2; exit 1; }
[ -s models/yolov3-tiny.onnx ] || { echo "detector model missing: scripts/model.sh failed" >&2; exit 1; }
# Headless Chromium, Debian's: a test opens a run's report.html in it (the page's text and
# a screenshot). Only the tests need it.
if ! command -v chromium >/dev/null; then
  echo "[test] installing Debian's chromium for the report page test" >&2
  export DEBIAN_FRONTEND=noninteractive
  apt-get update -qq && apt-get install -y -qq chromium >/dev/null
fi
# The Darknet -> ONNX conversion against OpenCV's importer; the on-car agent on a fake pal.
.venv/bin/python -m pytest -q tests/python 2>&1
cargo test --workspace --all-targets --features leaseway/libsumo 2>&1
# The point-mass study end to end over a real etcd: exits non-zero on a collision or overlap.
cargo run -q -p leaseway --features libsumo -- study --out target/ci-study >/dev/null
cargo run -q -p leaseway --features libsumo -- study --store memory --cars 12 --seed 3 --out target/ci-study-12 >/dev/null
echo "study runs: 2 passed, 0 failed"
# Hardware in the loop without a car: two emulated QCars at once in city-60-hil-two-cars
# (60+ simulated cars and pedestrians, real time; from the south and the west, reaching the
# box together), each through the lab's HTTP interface and its own agent; the one-car
# city-60-hil with 50 ms added each way and 5% loss between agent and car, through the
# on-car UDP protocol (real datagram loss; over HTTP the proxy can only model loss as TCP
# retransmission delay, run by hand: NETEM="50 0.05" scripts/hil-demo.sh); link loss; and
# the agent killed mid-crossing and restarted. Each exits 1 on a collision, a lease
# overlap, a car not crossing, or a car in a block without its lease (see each scenario's
# expectations).
cargo build --release -q -p leaseway --features libsumo
BIN="${CARGO_TARGET_DIR:-target}/release/leaseway"
# Two at a time: each run is real time and mostly waits on its clock (a run's step work is
# about a tenth of its period), and each has its own etcd, ports and output directory. Each
# one's output is shown once both have ended; either failing fails the suite.
together() {
  local logs; logs=$(mktemp -d)
  "$1" >"$logs/1" 2>&1 & local first=$!
  "$2" >"$logs/2" 2>&1 & local second=$!
  local rc1=0 rc2=0
  wait "$first" || rc1=$?
  wait "$second" || rc2=$?
  cat "$logs/1" "$logs/2"
  rm -rf "$logs"
  [ "$rc1" = 0 ] || { echo "$1 failed (exit $rc1)" >&2; return 1; }
  [ "$rc2" = 0 ] || { echo "$2 failed (exit $rc2)" >&2; return 1; }
}
hil_two_cars() { LEASEWAY="$BIN" OUT=target/ci-hil-two-cars SCENARIO=scenarios/city-60-hil-two-cars.toml scripts/hil-demo.sh; }
hil_netem_udp() { LEASEWAY="$BIN" OUT=target/ci-hil-netem-udp NETEM="50 0.05" LINK=udp scripts/hil-demo.sh; }
# Link loss: the link to the car is cut while it crosses; it must stand as a stopped
# obstacle, keep its lease, stay in SUMO, and nobody may hit it.
hil_link_loss() { LEASEWAY="$BIN" OUT=target/ci-hil-link-loss NETEM="0 0" CUT_LINK=crossing SCENARIO=scenarios/city-60-hil-link-loss.toml scripts/hil-demo.sh; }
# The agent dies mid-crossing (SIGKILL) and a new one starts 3 s later: it must take the
# car and its lease over (and its stand-in's blocks, where its leases ran out meanwhile) and
# finish the crossing inside the lease.
hil_agent_restart() { LEASEWAY="$BIN" OUT=target/ci-hil-agent-restart CUT_AGENT=crossing RESTART_AGENT=3 LINK=udp SCENARIO=scenarios/city-60-hil-agent-restart.toml scripts/hil-demo.sh; }
together hil_two_cars hil_netem_udp
together hil_agent_restart hil_link_loss
echo "hil runs: 4 passed, 0 failed"
# The paper's four experiments on physical cars alone (no co-simulation): `leaseway
# intersection` and an agent per emulated QCar; over the lab's HTTP interface every run,
# over the on-car protocol the two-car race and the blind car. Each exits 1 on a contact,
# an overlap, a car on a block without its lease, a car not crossing, the grid lease
# saving under 20% against the lock, the blind car unleased (or, unseen, hitting nobody),
# a car entering before the obstacle clears, a car whose agent died not being stood in
# for and handed its blocks back, or (last, with authentication on and a user per car) a
# car's user writing another car's state or the clock. One after another: their crossing
# times are compared.
LEASEWAY="$BIN" OUT=target/ci-lab-http scripts/lab.sh all
LEASEWAY="$BIN" OUT=target/ci-lab-udp LINK=udp scripts/lab.sh safety non-v2v
echo "lab runs: 16 passed, 0 failed"
