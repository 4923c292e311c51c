#!/usr/bin/env bash
# Hardware in the loop without a car: an etcd of its own, `leaseway qcar-emulator` (a
# rapier QCar behind the lab's HTTP interface and leaseway's on-car protocol) for each
# `[[physical]]` car of the scenario, `leaseway run scenarios/city-60-hil.toml` paced to
# the wall clock, and a `leaseway agent` per car joining the run for it
# (SCENARIO=scenarios/city-60-hil-two-cars.toml: two cars). With NETEM="50 0.05" the agent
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
# The project's etcd 3.5 (scripts/etcd35.sh) unless LEASEWAY_ETCD names another.
ETCD_35="$PWD/.cache/etcd-3.5/usr/bin"
if [ -n "${LEASEWAY_ETCD:-}" ]; then PATH="$(dirname "$(command -v "$LEASEWAY_ETCD")"):$PATH"
elif [ -x "$ETCD_35/etcd" ]; then PATH="$ETCD_35:$PATH"; fi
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
NAME=$(sed -n 's/^name *= *"\(.*\)"/\1/p' "$SCENARIO" | head -1)
POLICY=$(sed -n 's/^policy *= *"\(.*\)"/\1/p' "$SCENARIO" | head -1)
PREFIX="/leaseway/$NAME/$POLICY"
# One emulator and one agent per `[[physical]]` entry of the scenario ("id from turn" each),
# in order; the first car's files are agent.json, agent.log, emulator.log, the others' carry
# their id (agent-qcar2.json, ...). NETEM puts a proxy pair in front of every car; CUT_LINK
# and CUT_AGENT act on the first car.
mapfile -t CARS < <(awk '/^\[\[physical\]\]/{if(id!="")print id, from, turn; id="";from="";turn="straight";inp=1;next}
  /^\[/{if($0!~/^\[physical\./)inp=0}
  inp&&/^id *=/{gsub(/.*= *"|".*/,"");id=$0} inp&&/^from *=/{gsub(/.*= *"|".*/,"");from=$0} inp&&/^turn *=/{gsub(/.*= *"|".*/,"");turn=$0}
  END{if(id!="")print id, from, turn}' "$SCENARIO")
[ "${#CARS[@]}" -gt 0 ] || { echo "hil-demo: $SCENARIO has no [[physical]] car" >&2; exit 2; }
# Where each approach's lane starts on the mat (the box at 1.2..2.0, lanes 0.2 m off the
# centre lines, right-hand traffic) and the heading it drives.
pose_of() {
  case "$1" in
    south) echo "1.8,0 90" ;; north) echo "1.4,3.2 270" ;;
    west) echo "0,1.4 0" ;; east) echo "3.2,1.8 180" ;;
    *) echo "hil-demo: car from '$1': not south, north, east or west" >&2; exit 2 ;;
  esac
}
declare -A CAR_ARGS AGENT_PID
FIRST=""; FIRST_PROXIES=(); EMULATORS=(); N=0
for entry in "${CARS[@]}"; do
  read -r ID FROM TURN <<<"$entry"; N=$((N + 1))
  sfx="-$ID"; [ -n "$FIRST" ] || { FIRST=$ID; sfx=""; }
  POSE=$(pose_of "$FROM") || exit 2
  read -r START HEADING <<<"$POSE"
  HP=$(port); UP=$(port)
  # The car's own key: every datagram of the on-car protocol is sealed with it.
  KEY="$OUT/car-$ID.key"; rm -f "$KEY"; "$BIN" car-key "$KEY" >/dev/null
  "$BIN" qcar-emulator --http "127.0.0.1:$HP" --udp "127.0.0.1:$UP" --car-key "$KEY" --start "$START" --heading "$HEADING" \
    --lane-length 4.5 --seed "$N" >"$OUT/emulator$sfx.log" 2>&1 &
  pids+=($!); EMULATORS+=("$!:$OUT/emulator$sfx.log")
  CAR_HTTP="127.0.0.1:$HP"; CAR_UDP="127.0.0.1:$UP"
  if [ -n "${NETEM:-}" ]; then
    read -r DELAY LOSS <<<"$NETEM"
    NP=$(port); NU=$(port)
    "$BIN" netem --listen "127.0.0.1:$NP" --to "$CAR_HTTP" --delay-ms "$DELAY" --loss "$LOSS" >"$OUT/netem-tcp$sfx.log" 2>&1 &
    pids+=($!); [ "$ID" != "$FIRST" ] || FIRST_PROXIES+=($!)
    "$BIN" netem --udp --listen "127.0.0.1:$NU" --to "$CAR_UDP" --delay-ms "$DELAY" --loss "$LOSS" >"$OUT/netem-udp$sfx.log" 2>&1 &
    pids+=($!); [ "$ID" != "$FIRST" ] || FIRST_PROXIES+=($!)
    CAR_HTTP="127.0.0.1:$NP"; CAR_UDP="127.0.0.1:$NU"
  fi
  if [ "$LINK" = udp ]; then CAR_ARGS[$ID]="--qcar-udp $CAR_UDP --car-key $KEY"; else CAR_ARGS[$ID]="--qcar-http http://$CAR_HTTP"; fi
  CAR_ARGS[$ID]+=" --turn $TURN"
  AGENT_PID[$ID]=""
done
# An emulator that did not come up (a port taken, a bad pose) fails the demo here, not as a
# car the agent cannot reach for the whole run.
sleep 0.5
for e in "${EMULATORS[@]}"; do
  kill -0 "${e%%:*}" 2>/dev/null || { echo "hil-demo: the emulator ${e#*:} died:" >&2; cat "${e#*:}" >&2; exit 2; }
done
start_agent() { # ID FILE-SUFFIX
  # AGENT_TRACE=1 traces the agents alone (LEASEWAY_TRACE traces every process).
  # shellcheck disable=SC2086
  env ${AGENT_TRACE:+LEASEWAY_TRACE=$AGENT_TRACE} "$BIN" agent ${CAR_ARGS[$1]} --etcd "http://127.0.0.1:$EP" --prefix "$PREFIX" --id "$1" \
    --depart-at "$DEPART" --v-max "${VMAX:-0.5}" --report "$OUT/agent$2.json" >"$OUT/agent$2.log" 2>&1 &
  AGENT=$!
  AGENT_PID[$1]=$AGENT
  pids+=($AGENT)
}
for entry in "${CARS[@]}"; do
  read -r ID _ <<<"$entry"
  if [ "$ID" = "$FIRST" ]; then start_agent "$ID" ""; else start_agent "$ID" "-$ID"; fi
done
AGENT=${AGENT_PID[$FIRST]}
# Faults while the first car crosses: CUT_LINK=crossing kills the proxy between agent and car;
# CUT_AGENT=crossing kills the agent itself (SIGKILL: no goodbye), and with
# RESTART_AGENT=S starts a new one S seconds later, which must pick up the lease it held.
DONE="$OUT/.run-done"; rm -f "$DONE"
crossing() { etcdctl --endpoints "127.0.0.1:$EP" get "$PREFIX/car/$FIRST/state" --print-value-only 2>/dev/null | grep -q '"stage":"crossing"'; }
if [ "${CUT_LINK:-}" = crossing ]; then
  [ -n "${NETEM:-}" ] || { echo "hil-demo: CUT_LINK needs NETEM (the proxy it cuts)" >&2; exit 2; }
  ( while [ ! -e "$DONE" ]; do
      if crossing; then echo "hil-demo: the car is crossing: cutting its link" >&2; kill "${FIRST_PROXIES[@]}" 2>/dev/null; exit 0; fi
      sleep 0.1
    done ) &
  pids+=($!)
fi
if [ "${CUT_AGENT:-}" = crossing ]; then
  ( while [ ! -e "$DONE" ]; do
      if crossing; then
        echo "hil-demo: the car is crossing: killing its agent" >&2; kill -9 "$AGENT" 2>/dev/null
        if [ -n "${RESTART_AGENT:-}" ]; then
          sleep "$RESTART_AGENT"; echo "hil-demo: restarting the agent" >&2; start_agent "$FIRST" "-restarted"; wait "$AGENT"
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
for p in "${AGENT_PID[@]}"; do wait "$p" 2>/dev/null || true; done
# A restarted agent runs in the watcher's subshell; it ends with the run as the first would.
if [ -n "${WATCHER:-}" ]; then wait "$WATCHER" 2>/dev/null || true; fi
for log in "$OUT"/agent*.log; do sed -n '/^agent /,$p' "$log"; done
exit $rc
