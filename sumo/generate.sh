#!/usr/bin/env bash
# Regenerates every committed SUMO network from its sources: bash sumo/generate.sh
set -euo pipefail
cd "$(dirname "$0")"
NETCONVERT="${NETCONVERT:-../.venv/bin/netconvert}"
[ -x "$NETCONVERT" ] || { echo "netconvert not found at $NETCONVERT: run scripts/setup.sh first" >&2; exit 1; }
for scale in lab city; do
  extra=(); radius=0
  if [ "$scale" = city ]; then extra=(--connection-files city/crossroads.con.xml --walkingareas); radius=4; fi
  # actuated: the same traffic light with netconvert's actuated program (gaps in the
  # detectors it places on each approach end a green early). Both lights get a 2 s
  # all-red clearance after each yellow, as deployed lights have: without one (netconvert's
  # default) a car that entered on yellow was still in the box when the crossing street's
  # green began, and SUMO's own drivers collided there.
  for variant in leaseway priority traffic_light actuated allway_stop; do
    type=$variant; tls=static
    [ "$variant" = leaseway ] && type=priority
    [ "$variant" = actuated ] && { type=traffic_light; tls=actuated; }
    sed "s/JUNCTION_TYPE/$type/" "$scale/crossroads.nod.xml" > "/tmp/leaseway-$scale-$variant.nod.xml"
    "$NETCONVERT" --node-files "/tmp/leaseway-$scale-$variant.nod.xml" --edge-files "$scale/crossroads.edg.xml" \
      --output-file "$scale/$variant.net.xml" --no-turnarounds --offset.disable-normalization true \
      --default.junctions.radius "$radius" --tls.default-type "$tls" --tls.allred.time 2 --no-warnings true \
      "${extra[@]}" >/dev/null
    rm -f "/tmp/leaseway-$scale-$variant.nod.xml"
    echo "wrote sumo/$scale/$variant.net.xml"
  done
done
