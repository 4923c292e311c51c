#!/usr/bin/env bash
# Idempotent set-up of everything leaseway needs on a fresh Debian machine:
# etcd (Debian etcd-server/etcd-client 3.4.x, and 3.5 from Debian trixie's packages in
# .cache/etcd-3.5, which leaseway starts: scripts/etcd35.sh), protoc (for the etcd-client crate), g++
# (for the libsumo-cpp backend's shim),
# the X/GL libraries SUMO's wheels load even headless, and the project virtualenv
# (.venv) with SUMO 1.28 and onnxruntime pinned from PyPI, and the detector model
# (scripts/model.sh). Safe to run again: it only installs what is missing.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
log() { printf '[setup] %s\n' "$*" >&2; }

need_apt=()
command -v etcd    >/dev/null 2>&1 || need_apt+=(etcd-server)
command -v etcdctl >/dev/null 2>&1 || need_apt+=(etcd-client)
command -v protoc  >/dev/null 2>&1 || need_apt+=(protobuf-compiler)
# A C++ compiler for the shim over SUMO's C++ library (--backend libsumo-cpp).
command -v c++     >/dev/null 2>&1 || need_apt+=(g++)
for lib in libx11-6 libxext6 libxrender1 libgl1; do
  dpkg -s "$lib" >/dev/null 2>&1 || need_apt+=("$lib")
done
if [ ${#need_apt[@]} -gt 0 ]; then
  log "installing Debian packages: ${need_apt[*]}"
  export DEBIAN_FRONTEND=noninteractive
  apt-get update -qq
  apt-get install -y -qq "${need_apt[@]}" >/dev/null
fi

bash "$root/scripts/etcd35.sh"

venv="$root/.venv"
py="${LEASEWAY_PYTHON:-python3}"
if [ ! -x "$venv/bin/python" ]; then
  log "creating virtualenv $venv"
  "$py" -m venv "$venv"
fi
# opencv-python-headless stays on 4.x: OpenCV 5 dropped the Darknet importer that the
# model conversion test checks against.
pins=(eclipse-sumo==1.28.0 libsumo==1.28.0 traci==1.28.0 sumolib==1.28.0
      onnxruntime==1.32.0 onnx==1.23.2 opencv-python-headless==4.12.0.88 pytest numpy)
if ! "$venv/bin/python" - "${pins[@]}" >/dev/null 2>&1 <<'PY'
import importlib.metadata as m, sys
for p in sys.argv[1:]:
    name, _, ver = p.partition("==")
    assert not ver or m.version(name) == ver, p
    m.version(name)
import libsumo, traci, sumolib, onnxruntime, onnx, cv2
PY
then
  # About 1.4 GB installed, and as much again unpacking: say so plainly when the disk
  # cannot hold it, rather than leave pip's "No space left on device" half-way through.
  free_mb=$(df -Pm "$venv" | awk 'NR == 2 { print $4 }')
  if [ "${free_mb:-0}" -lt 3000 ]; then
    log "error: ${free_mb:-?} MB free on the disk of $venv; the SUMO virtualenv needs about 3000 MB while it installs"
    exit 1
  fi
  log "installing SUMO 1.28, onnxruntime, onnx, OpenCV into $venv (about 1.4 GB, a few minutes cold)"
  "$venv/bin/pip" install -q --disable-pip-version-check --no-cache-dir "${pins[@]}"
fi
"$root/scripts/model.sh"
log "ok: etcd $("$root/.cache/etcd-3.5/usr/bin/etcd" --version 2>/dev/null | head -1 | awk '{print $3}') (and $(etcd --version 2>/dev/null | head -1 | awk '{print $3}') on PATH), SUMO $("$venv/bin/python" -c 'import importlib.metadata as m; print(m.version("eclipse-sumo"))')"
