#!/usr/bin/env bash
# Hardware in the loop without a car: an etcd of its own, `leaseway qcar-emulator` (a
# rapier QCar behind the lab's HTTP interface and leaseway's on-car protocol),
# `leaseway run scenarios/city-60-hil.toml` paced to the wall clock, and
# `leaseway agent` joining the run for the emulated car. With NETEM="50 0.05" the agent
# reaches the car through `leaseway netem` (50 ms each way, 5% loss). LINK=udp uses the
# on-car protocol instead of HTTP. Outputs in $OUT (default out/hil): report.json (the
# run), agent.json, tripinfo.xml, collisions.xml, and each process's log. With
# CUT_LINK=crossing (and NETEM, e.g. "0 0") the proxy is killed as soon as the car's state
# says it is crossing: link loss in the middle of the box. CUT_AGENT=crossing kills the
# agent instead (RESTART_AGENT=S starts a new one S seconds later).
# Usage: scripts/hil-demo.sh [extra `leaseway run` arguments]
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
OUT=${OUT:-out/hil}
BIN=${LEASEWAY:-./target/release/leaseway}
SCENARIO=${SCENARIO:-scenarios/city-60-hil.toml}
DEPART=${DEPART:-15}
LINK=${LINK:-http}
mkdir -p "$OUT"
OUT=$(cd "$OUT" && pwd)
[ -x "$BIN" ] || { echo "hil-demo: $BIN missing: build with cargo build --release -p leaseway --features libsumo" >&2; exit 2; }
command -v etcd >/dev/null || { echo "hil-demo: etcd missing: run scripts/setup.sh" >&2; exit 2; }
port() { python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1",0)); print(s.getsockname()[1])'; }
pids=()
cleanup() { for p in "${pids[@]}"; do kill "$p" 2>/dev/null || true; done; wait 2>/dev/null || true; if [ -n "${ETCD_DATA:-}" ]; then rm -rf "$ETCD_DATA"; fi; }
trap cleanup EXIT
EP=$(port); PP=$(port); HP=$(port); UP=$(port)
# etcd's data on tmpfs where there is one (as `leaseway run` does for its own etcd): on this
# 2-core machine an fsync on disk stalls a 10 Hz step now and then. ETCD_DATA overrides.
if [ -z "${ETCD_DATA:-}" ]; then
  if [ -d /dev/shm ]; then ETCD_DATA=$(mktemp -d /dev/shm/leaseway-hil-etcd.XXXXXX); else ETCD_DATA="$OUT/etcd-data"; fi
fi
rm -rf "$ETCD_DATA"
etcd --data-dir "$ETCD_DATA" --listen-client-urls "http://127.0.0.1:$EP" --advertise-client-urls "http://127.0.0.1:$EP" \
  --listen-peer-urls "http://127.0.0.1:$PP" --initial-advertise-peer-urls "http://127.0.0.1:$PP" --initial-cluster "default=http://127.0.0.1:$PP" >"$OUT/etcd.log" 2>&1 &
pids+=($!)
for _ in $(seq 50); do etcdctl --endpoints "127.0.0.1:$EP" endpoint health >/dev/null 2>&1 && break; sleep 0.2; done
"$BIN" qcar-emulator --http "127.0.0.1:$HP" --udp "127.0.0.1:$UP" --lane-length 4.5 >"$OUT/emulator.log" 2>&1 &
pids+=($!)
CAR_HTTP="127.0.0.1:$HP"; CAR_UDP="127.0.0.1:$UP"
if [ -n "${NETEM:-}" ]; then
  read -r DELAY LOSS <<<"$NETEM"
  NP=$(port); NU=$(port)
  "$BIN" netem --listen "127.0.0.1:$NP" --to "$CAR_HTTP" --delay-ms "$DELAY" --loss "$LOSS" >"$OUT/netem-tcp.log" 2>&1 &
  pids+=($!); NETEM_PIDS=($!)
  "$BIN" netem --udp --listen "127.0.0.1:$NU" --to "$CAR_UDP" --delay-ms "$DELAY" --loss "$LOSS" >"$OUT/netem-udp.log" 2>&1 &
  pids+=($!); NETEM_PIDS+=($!)
  CAR_HTTP="127.0.0.1:$NP"; CAR_UDP="127.0.0.1:$NU"
fi
NAME=$(sed -n 's/^name *= *"\(.*\)"/\1/p' "$SCENARIO" | head -1)
POLICY=$(sed -n 's/^policy *= *"\(.*\)"/\1/p' "$SCENARIO" | head -1)
PREFIX="/leaseway/$NAME/$POLICY"
if [ "$LINK" = udp ]; then CAR=(--qcar-udp "$CAR_UDP"); else CAR=(--qcar-http "http://$CAR_HTTP"); fi
start_agent() {
  # AGENT_TRACE=1 traces the agent alone (LEASEWAY_TRACE traces every process).
  env ${AGENT_TRACE:+LEASEWAY_TRACE=$AGENT_TRACE} "$BIN" agent "${CAR[@]}" --etcd "http://127.0.0.1:$EP" --prefix "$PREFIX" --id qcar1 \
    --depart-at "$DEPART" --v-max "${VMAX:-0.5}" --report "$OUT/agent$1.json" >"$OUT/agent$1.log" 2>&1 &
  AGENT=$!
  pids+=($AGENT)
}
start_agent ""
# Faults while the car crosses: CUT_LINK=crossing kills the proxy between agent and car;
# CUT_AGENT=crossing kills the agent itself (SIGKILL: no goodbye), and with
# RESTART_AGENT=S starts a new one S seconds later, which must pick up the lease it held.
DONE="$OUT/.run-done"; rm -f "$DONE"
crossing() { etcdctl --endpoints "127.0.0.1:$EP" get "$PREFIX/car/qcar1/state" --print-value-only 2>/dev/null | grep -q '"stage":"crossing"'; }
if [ "${CUT_LINK:-}" = crossing ]; then
  [ -n "${NETEM:-}" ] || { echo "hil-demo: CUT_LINK needs NETEM (the proxy it cuts)" >&2; exit 2; }
  ( while [ ! -e "$DONE" ]; do
      if crossing; then echo "hil-demo: the car is crossing: cutting its link" >&2; kill "${NETEM_PIDS[@]}" 2>/dev/null; exit 0; fi
      sleep 0.1
    done ) &
  pids+=($!)
fi
if [ "${CUT_AGENT:-}" = crossing ]; then
  ( while [ ! -e "$DONE" ]; do
      if crossing; then
        echo "hil-demo: the car is crossing: killing its agent" >&2; kill -9 "$AGENT" 2>/dev/null
        if [ -n "${RESTART_AGENT:-}" ]; then
          sleep "$RESTART_AGENT"; echo "hil-demo: restarting the agent" >&2; start_agent "-restarted"; wait "$AGENT"
        fi
        exit 0
      fi
      sleep 0.1
    done ) &
  WATCHER=$!
fi
set +e
"$BIN" run "$SCENARIO" --etcd "http://127.0.0.1:$EP" --out "$OUT" "$@" 2>"$OUT/run.log"
rc=$?
touch "$DONE"
set -e
wait "$AGENT" 2>/dev/null || true
# A restarted agent runs in the watcher's subshell; it ends with the run as the first would.
if [ -n "${WATCHER:-}" ]; then wait "$WATCHER" 2>/dev/null || true; fi
for log in "$OUT"/agent*.log; do sed -n '/^agent /,$p' "$log"; done
exit $rc
