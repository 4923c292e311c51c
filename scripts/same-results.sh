#!/usr/bin/env bash
# Runs one leaseway binary over the paper scenarios and city-60 seeds, or compares two such
# runs: the proof that a change meant to keep behaviour keeps it. report.json is compared
# with its wall-clock fields removed, SUMO's tripinfo.xml byte for byte after its header.
#
#   scripts/same-results.sh run BIN DIR [SEEDS]   # SEEDS: default 1-12
#   scripts/same-results.sh compare DIR_A DIR_B
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
case "${1:-}" in
run)
  bin=$2 out=$3 seeds=${4:-1-12}
  lo=${seeds%-*} hi=${seeds#*-}
  for sc in scenarios/paper-*.toml; do
    name=$(basename "$sc" .toml)
    echo "[same-results] $name" >&2
    "$bin" run "$sc" --store memory --out "$out/$name" >"$out.$name.log" 2>&1 || true
  done
  for s in $(seq "$lo" "$hi"); do
    echo "[same-results] city-60 seed $s" >&2
    "$bin" run scenarios/city-60.toml --store memory --seed "$s" --out "$out/city-60-s$s" \
      >"$out.city-60-s$s.log" 2>&1 || true
  done
  ;;
compare)
  a=$2 b=$3 bad=0 n=0
  strip() { python3 - "$1" <<'PY'
import json, sys
# Measured on the wall clock: they differ from run to run.
WALL = {"wall_seconds", "realtime", "latency_ms", "ms_per_car_frame", "loop_ms_p50", "loop_ms_p99"}
def clean(v):
    if isinstance(v, dict):
        return {k: clean(x) for k, x in v.items() if k not in WALL}
    if isinstance(v, list):
        return [clean(x) for x in v]
    return v
print(json.dumps(clean(json.load(open(sys.argv[1]))), indent=1, sort_keys=True))
PY
  }
  while IFS= read -r f; do
    rel=${f#"$a"/}
    n=$((n + 1))
    if [ ! -f "$b/$rel" ]; then echo "missing in $b: $rel"; bad=$((bad + 1)); continue; fi
    case "$rel" in
    *report.json) cmp -s <(strip "$f") <(strip "$b/$rel") || { echo "differs: $rel"; bad=$((bad + 1)); } ;;
    # (SUMO's header comment names the date and the output paths.)
    *) cmp -s <(sed '1,/-->/d' "$f") <(sed '1,/-->/d' "$b/$rel") || { echo "differs: $rel"; bad=$((bad + 1)); } ;;
    esac
  done < <(find "$a" -type f \( -name report.json -o -name tripinfo.xml \) | sort)
  [ "$n" -gt 0 ] || { echo "no outputs under $a"; exit 2; }
  echo "$((n - bad)) passed, $bad failed"
  [ "$bad" -eq 0 ]
  ;;
*) sed -n '2,8p' "$0"; exit 2 ;;
esac
