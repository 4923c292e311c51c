#!/usr/bin/env bash
# The paper's four experiments on physical cars alone, no co-simulation: an etcd of its
# own, a `leaseway qcar-emulator` per car (a rapier QCar behind the lab's HTTP interface
# and the on-car protocol; on the real mat, the cars themselves), `leaseway intersection`
# serving the clock and the frames and refereeing, and a `leaseway agent` per car.
#   efficiency  two cars at right angles, under the lock, the lease and the grid lease:
#               crossing time (first in to last out) and the saving against the lock
#   safety      two cars setting off at the same instant at right angles, lease and grid
#               lease: no contact, no overlap
#   non-v2v     a blind non-V2V car (driven by the intersection, no agent) seen only by
#               one connected car (the other's range is 0.3 m): its priority lease
#               reaches the other car through etcd; and the control run, where nobody
#               sees it and it hits the other car
#   obstacle    an obstacle in the box from 3 s to 12 s: nobody enters before it clears
#   link-loss   one car's link cut for 3 s while it crosses: its agent keeps its lease,
#               the other car waits, and it finishes once the link is back
#   agent-restart  one car's agent killed while it crosses, a new one 5 s later: a stopped
#               obstacle stands in for the car once its lease runs out, the other car
#               waits, and the new agent takes the car and its blocks over
#   access      etcd's authentication turned on (`leaseway etcd-access`), each car's agent
#               its own user and the intersection another: the lease run as before, and
#               one car's user refused when it writes the other car's state or the clock
#               (run last: the lab's etcd keeps authentication on)
# Usage: scripts/lab.sh [EXPERIMENT...]  (efficiency, safety, non-v2v, obstacle, link-loss,
# agent-restart, access;
# default all)
# Variables: OUT (default out/lab), LINK=http|udp (the agents' link to the cars),
# LEASEWAY (the binary). Each run's files: OUT/EXPERIMENT/RUN/{report.json, intersection.log,
# agent-ID.json, agent-ID.log, emulator-ID.log}; OUT/lab.md sums them up. Exits 1 when a
# run has a problem (a contact, an overlap, a car on a block without its lease, a car
# that did not cross, an experiment's own check).
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
OUT=${OUT:-out/lab}
BIN=${LEASEWAY:-./target/release/leaseway}
LINK=${LINK:-http}
WHAT=" ${*:-all} "
mkdir -p "$OUT"
OUT=$(cd "$OUT" && pwd)
[ -x "$BIN" ] || { echo "lab: $BIN missing: build with cargo build --release -p leaseway" >&2; exit 2; }
ETCD_35="$PWD/.cache/etcd-3.5/usr/bin"
if [ -n "${LEASEWAY_ETCD:-}" ]; then PATH="$(dirname "$(command -v "$LEASEWAY_ETCD")"):$PATH"
elif [ -x "$ETCD_35/etcd" ]; then PATH="$ETCD_35:$PATH"; fi
command -v etcd >/dev/null || { echo "lab: etcd missing: run scripts/setup.sh" >&2; exit 2; }
port() { python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1",0)); print(s.getsockname()[1])'; }
pids=()
cleanup() { for p in "${pids[@]}"; do kill "$p" 2>/dev/null || true; done; wait 2>/dev/null || true; [ -z "${ETCD_DATA:-}" ] || rm -rf "$ETCD_DATA"; }
trap cleanup EXIT
EP=$(port); PP=$(port)
if [ -d /dev/shm ]; then ETCD_DATA=$(mktemp -d /dev/shm/leaseway-lab-etcd.XXXXXX); else ETCD_DATA=$(mktemp -d); fi
etcd --data-dir "$ETCD_DATA" --listen-client-urls "http://127.0.0.1:$EP" --advertise-client-urls "http://127.0.0.1:$EP" \
  --listen-peer-urls "http://127.0.0.1:$PP" --initial-advertise-peer-urls "http://127.0.0.1:$PP" \
  --initial-cluster "default=http://127.0.0.1:$PP" >"$OUT/etcd.log" 2>&1 &
pids+=($!)
for _ in $(seq 100); do etcdctl --endpoints "127.0.0.1:$EP" endpoint health >/dev/null 2>&1 && break; sleep 0.2; done
etcdctl --endpoints "127.0.0.1:$EP" endpoint health >/dev/null 2>&1 || { echo "lab: etcd did not start:" >&2; cat "$OUT/etcd.log" >&2; exit 2; }

# Where each approach's lane starts on the mat (the box at 1.2..2.0) and its heading.
pose_of() {
  case "$1" in
    south) echo "1.8,0 90" ;; north) echo "1.4,3.2 270" ;;
    west) echo "0,1.4 0" ;; east) echo "3.2,1.8 180" ;;
  esac
}

# run_one EXPERIMENT RUN "INTERSECTION ARGS" CAR... (each car "ID FROM TURN DEPART_S [AGENT ARGS]")
run_one() {
  local exp=$1 run=$2 ix_args=$3; shift 3
  local dir="$OUT/$exp/$run" prefix="/leaseway/lab/$exp/$run" ids=() agents=() n=0
  rm -rf "$dir"; mkdir -p "$dir"
  for car in "$@"; do read -r id _ <<<"$car"; ids+=("$id"); done
  # shellcheck disable=SC2086
  local ix_user="" car_user=""
  [ -z "${ACCESS:-}" ] || ix_user="--etcd-user intersection --etcd-password-file $ACCESS/intersection.password"
  # shellcheck disable=SC2086
  "$BIN" intersection --etcd "http://127.0.0.1:$EP" --prefix "$prefix" --fresh $ix_user \
    --cars "$(IFS=,; echo "${ids[*]}")" --duration 60 --out "$dir" $ix_args >"$dir/summary.txt" 2>"$dir/intersection.log" &
  local ix=$!; pids+=($ix)
  for _ in $(seq 100); do
    etcdctl --endpoints "127.0.0.1:$EP" get "$prefix/clock" --print-value-only 2>/dev/null | grep -q running && break
    kill -0 "$ix" 2>/dev/null || break; sleep 0.1
  done
  for car in "$@"; do
    read -r id from turn depart extra <<<"$car"; n=$((n + 1))
    read -r start heading <<<"$(pose_of "$from")"
    local hp up key="$dir/car-$id.key"
    hp=$(port); up=$(port)
    "$BIN" car-key "$key" >/dev/null
    "$BIN" qcar-emulator --http "127.0.0.1:$hp" --udp "127.0.0.1:$up" --car-key "$key" --start "$start" \
      --heading "$heading" --lane-length 4.5 --seed "$n" >"$dir/emulator-$id.log" 2>&1 &
    pids+=($!)
    # The agent starts once the car answers (it would count the refused first reads as faults).
    for _ in $(seq 100); do python3 -c 'import socket,sys; socket.create_connection(("127.0.0.1", int(sys.argv[1])), 0.2)' "$hp" 2>/dev/null && break; sleep 0.1; done
    local link="--qcar-http http://127.0.0.1:$hp"
    [ "$LINK" != udp ] || link="--qcar-udp 127.0.0.1:$up --car-key $key"
    if [ "${CUT_CAR:-}" = "$id" ]; then
      # Through a proxy that is cut for CUT_S seconds once the car's state says it is
      # crossing, then started again on the same port.
      local np proxy_args
      np=$(port)
      proxy_args="--listen 127.0.0.1:$np --to 127.0.0.1:$hp --delay-ms 0 --loss 0"
      link="--qcar-http http://127.0.0.1:$np"
      if [ "$LINK" = udp ]; then proxy_args="--udp --listen 127.0.0.1:$np --to 127.0.0.1:$up --delay-ms 0 --loss 0"; link="--qcar-udp 127.0.0.1:$np --car-key $key"; fi
      # shellcheck disable=SC2086
      "$BIN" netem $proxy_args >"$dir/netem-$id.log" 2>&1 &
      local proxy=$!; pids+=($proxy)
      ( until etcdctl --endpoints "127.0.0.1:$EP" get "$prefix/car/$id/state" --print-value-only 2>/dev/null | grep -q '"stage":"crossing"'; do
          kill -0 "$ix" 2>/dev/null || exit 0; sleep 0.1; done
        echo "lab: $id is crossing: cutting its link for $CUT_S s" >&2; kill "$proxy"
        sleep "$CUT_S"; echo "lab: $id's link is back" >&2
        # shellcheck disable=SC2086
        exec "$BIN" netem $proxy_args >>"$dir/netem-$id.log" 2>&1 ) 2>>"$dir/intersection.log" &
      pids+=($!)
    fi
    [ -z "${ACCESS:-}" ] || car_user="--etcd-user car-$id --etcd-password-file $ACCESS/car-$id.password"
    # shellcheck disable=SC2206
    local cmd=("$BIN" agent $link --etcd "http://127.0.0.1:$EP" --prefix "$prefix" --id "$id" --turn "$turn"
      --depart-at "$depart" --duration 90 $extra $car_user)
    "${cmd[@]}" --report "$dir/agent-$id.json" >"$dir/agent-$id.log" 2>&1 &
    local agent=$!
    agents+=($agent); pids+=($agent)
    if [ "${KILL_AGENT:-}" = "$id" ]; then
      # Its agent killed (no goodbye) once the car's state says it is crossing; a new one
      # KILL_S seconds later.
      ( until etcdctl --endpoints "127.0.0.1:$EP" get "$prefix/car/$id/state" --print-value-only 2>/dev/null | grep -q '"stage":"crossing"'; do
          kill -0 "$ix" 2>/dev/null || exit 0; sleep 0.1; done
        echo "lab: $id is crossing: killing its agent" >&2; kill -9 "$agent"
        sleep "$KILL_S"; echo "lab: a new agent for $id" >&2
        exec "${cmd[@]}" --report "$dir/agent-$id-restarted.json" >"$dir/agent-$id-restarted.log" 2>&1 ) 2>>"$dir/intersection.log" &
      agents+=($!); pids+=($!)
    fi
  done
  local rc=0
  wait "$ix" || rc=$?
  for a in "${agents[@]}"; do wait "$a" 2>/dev/null || true; done
  cat "$dir/summary.txt"
  [ "$rc" = 0 ] || { echo "lab: $exp/$run: the intersection exited $rc (see $dir/intersection.log)" >&2; tail -5 "$dir/intersection.log" >&2; }
  return "$rc"
}

field() { python3 -c 'import json,sys; r=json.load(open(sys.argv[1])); v=eval(sys.argv[2], {}, {"r": r}); print("-" if v is None else (f"{v:.2f}" if isinstance(v, float) else v))' "$@"; }
want() { [[ "$WHAT" == *" all "* || "$WHAT" == *" $1 "* ]]; }
failed=0
note() { echo "$*" >>"$OUT/lab.md"; }
: >"$OUT/lab.md"
note "# The paper's experiments on physical cars alone (link: $LINK)"
note ""
note "| experiment | run | crossing time s | saving vs lock | contacts | overlaps | outside lease steps | check |"
note "|---|---|---:|---:|---:|---:|---:|---|"
row() { # EXP RUN [CHECK [ok: the run's own problems are expected]]
  local r="$OUT/$1/$2/report.json" check
  if [ ! -s "$r" ]; then note "| $1 | $2 | - | - | - | - | - | FAILED: no report |"; failed=1; return; fi
  check=$(field "$r" '"; ".join(r["problems"]) or "ok"')
  if [ -n "${4:-}" ]; then check=$3
  elif [ "$check" != ok ]; then check="FAILED: $check"; failed=1
  elif [ -n "${3:-}" ]; then check=$3; fi
  note "| $1 | $2 | $(field "$r" 'r["crossing_time_s"]') | ${SAVING:--} | $(field "$r" 'len(r["contacts"])') | $(field "$r" 'r["overlaps"]') | $(field "$r" 'sum(c["outside_lease_steps"] for c in r["cars"])') | $check |"
}
# The south car sets off 0.3 s before the west car (9 cm ahead at 0.3 m/s): together, in
# the order the grid lease can use (the south car's first block is the west car's last).
SOUTH="qcar-s south straight 1"; WEST="qcar-w west straight 1.3"

if want efficiency; then
  for p in lock lease lease-grid; do
    run_one efficiency "$p" "--policy $p" "$SOUTH" "$WEST" || failed=1
  done
  # The other order: the west car first, whose last block is the south car's first.
  run_one efficiency lease-grid-west-first "--policy lease-grid" "qcar-s south straight 1.3" "qcar-w west straight 1" || failed=1
  lock=$(field "$OUT/efficiency/lock/report.json" 'r["crossing_time_s"]' 2>/dev/null || echo -)
  for p in lock lease lease-grid lease-grid-west-first; do
    t=$(field "$OUT/efficiency/$p/report.json" 'r["crossing_time_s"]' 2>/dev/null || echo -)
    SAVING=$(python3 -c "import sys; l,t=sys.argv[1:]; print('-' if '-' in (l,t) else f'{1-float(t)/float(l):.0%}')" "$lock" "$t")
    [ "$p" != lock ] || SAVING=-
    if [ "$p" = lease-grid ] && ! python3 -c "import sys; sys.exit(0 if sys.argv[1].endswith('%') and int(sys.argv[1][:-1]) >= 20 else 1)" "$SAVING"; then
      row efficiency "$p" "FAILED: the grid lease saves $SAVING against the lock (the paper: 30%; wanted at least 20%)" ok; failed=1
    else row efficiency "$p"; fi
    SAVING=
  done
fi
if want safety; then
  # Both set off at the same instant: whoever's guarded transaction lands first goes first.
  for p in lease lease-grid; do
    run_one safety "$p" "--policy $p" "$SOUTH" "qcar-w west straight 1" || failed=1
    row safety "$p"
  done
fi
if want non-v2v; then
  # A blind car from the north crosses qcar-e's lane in the box about 9.4-13.5 s, when
  # qcar-e (setting off at 6 s) would be there. qcar-s sees it (range 3 m) and leases for
  # it; qcar-e sees nothing itself (--range 0.3): what it yields to reaches it through
  # etcd. The control run: nobody sees the blind car, and it must hit qcar-e.
  BLIND="--policy lease --blind north@4"
  run_one non-v2v lease "$BLIND" "qcar-s south straight 5" "qcar-e east straight 4.3 --range 0.3" || failed=1
  r="$OUT/non-v2v/lease/report.json"
  if [ -s "$r" ] && [ "$(field "$r" '"blind-1" in r["leased_for"]')" = True ]; then row non-v2v lease "the blind car got a priority lease"
  else row non-v2v lease "FAILED: no priority lease for the blind car"; failed=1; fi
  run_one non-v2v unseen "$BLIND" "qcar-s south straight 5 --range 0.3" "qcar-e east straight 4.3 --range 0.3" || true
  r="$OUT/non-v2v/unseen/report.json"
  if [ -s "$r" ] && [ "$(field "$r" 'any("blind-1" in (x["a"], x["b"]) for x in r["contacts"])')" = True ]; then
    row non-v2v unseen "control: unseen, the blind car hits a car (as it must)" ok
  else row non-v2v unseen "FAILED: the control run's blind car hit nobody" ok; failed=1; fi
fi
if want obstacle; then
  run_one obstacle lease "--policy lease --obstacle 0.2,-0.2,3,12" "$SOUTH" "$WEST" || failed=1
  r="$OUT/obstacle/lease/report.json"
  first=$( [ -s "$r" ] && field "$r" 'min((c["entered_s"] for c in r["cars"] if c["entered_s"] is not None), default=None)' || echo -)
  if [ "$first" != - ] && python3 -c "import sys; sys.exit(0 if float(sys.argv[1]) >= 12 else 1)" "$first"; then
    row obstacle lease "first entry at $first s, after the obstacle cleared (12 s)"
  else row obstacle lease "FAILED: first entry at $first s, before the obstacle cleared (12 s)"; failed=1; fi
fi
if want link-loss; then
  # qcar-s's link is cut for 3 s while it crosses: its car stops (the emulator's
  # watchdog), its agent keeps its lease for it, qcar-w waits, and it finishes once the
  # link is back.
  CUT_CAR=qcar-s CUT_S=3 run_one link-loss lease "--policy lease" "$SOUTH" "$WEST" || failed=1
  r="$OUT/link-loss/lease/report.json"
  if [ -s "$r" ] && [ "$(field "$r" 'next(c for c in r["cars"] if c["id"] == "qcar-s")["lost_s"] > 1')" = True ]; then
    row link-loss lease "qcar-s lost $(field "$r" 'next(c for c in r["cars"] if c["id"] == "qcar-s")["lost_s"]') s, crossed after it came back"
  else row link-loss lease "FAILED: qcar-s was never lost" ok; failed=1; fi
fi
if want agent-restart; then
  KILL_AGENT=qcar-s KILL_S=5 run_one agent-restart lease "--policy lease" "$SOUTH" "$WEST" || failed=1
  r="$OUT/agent-restart/lease/report.json"
  if [ -s "$r" ] && [ "$(field "$r" '(lambda c: c["lost_s"] > 2 and c["hand_overs"] >= 1)(next(c for c in r["cars"] if c["id"] == "qcar-s"))')" = True ]; then
    row agent-restart lease "qcar-s lost $(field "$r" 'next(c for c in r["cars"] if c["id"] == "qcar-s")["lost_s"]') s, its stand-in's blocks handed back $(field "$r" 'next(c for c in r["cars"] if c["id"] == "qcar-s")["hand_overs"]')x"
  else row agent-restart lease "FAILED: qcar-s was never lost, or its stand-in's blocks never handed back" ok; failed=1; fi
fi
if want access; then
  # Each car's own user, the intersection's, and root's (for this script's etcdctl), made
  # on the lab's etcd, which then has authentication on.
  prefix=/leaseway/lab/access/lease
  if "$BIN" etcd-access --etcd "http://127.0.0.1:$EP" --prefix "$prefix" --cars qcar-s,qcar-w \
      --out "$OUT/access/users" >"$OUT/access-users.txt" 2>&1; then
    ETCDCTL_USER="root:$(cat "$OUT/access/users/root.password")"; export ETCDCTL_USER
    ACCESS="$OUT/access/users" run_one access lease "--policy lease" "$SOUTH" "$WEST" || failed=1
    as_s() { ETCDCTL_USER="car-qcar-s:$(cat "$OUT/access/users/car-qcar-s.password")" etcdctl --endpoints "127.0.0.1:$EP" put "$1" x >/dev/null 2>&1; }
    if ! as_s "$prefix/car/qcar-w/state" && ! as_s "$prefix/clock" && as_s "$prefix/car/qcar-s/probe"; then
      row access lease "qcar-s's user refused on qcar-w's state and the clock"
    else row access lease "FAILED: qcar-s's user wrote qcar-w's state or the clock, or not its own keys" ok; failed=1; fi
  else
    note "| access | lease | - | - | - | - | - | FAILED: etcd-access: $(tail -1 "$OUT/access-users.txt") |"; failed=1
  fi
fi
echo
cat "$OUT/lab.md"
exit $failed
