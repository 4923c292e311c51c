#!/usr/bin/env bash
# etcd 3.5 for leaseway, from Debian 13 (trixie)'s packages, without touching the system's
# apt: its own source list, state and cache under .cache/apt-trixie, the two packages
# (etcd-server, etcd-client 3.5.16; they need only libc6 >= 2.34) unpacked with dpkg-deb
# into .cache/etcd-3.5. leaseway starts that etcd (LEASEWAY_ETCD=etcd for the one on PATH).
# Idempotent: does nothing when it is there.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
dest="$root/.cache/etcd-3.5"
log() { printf '[setup] %s\n' "$*" >&2; }
# The version is read whole before it is matched: `etcd --version | grep -q` lets grep exit
# at the first line, etcd dies of SIGPIPE writing the rest, and pipefail fails the check.
version_of() { "$1" --version 2>/dev/null || true; }
if [ -x "$dest/usr/bin/etcd" ] && [[ "$(version_of "$dest/usr/bin/etcd")" == "etcd Version: 3.5."* ]]; then
  exit 0
fi
apt_dir="$root/.cache/apt-trixie"
mkdir -p "$apt_dir"/{state/lists/partial,cache/archives/partial,debs}
echo "deb [signed-by=/usr/share/keyrings/debian-archive-keyring.gpg] http://deb.debian.org/debian trixie main" \
  >"$apt_dir/sources.list"
opts=(-o "Dir::Etc::sourcelist=$apt_dir/sources.list" -o "Dir::Etc::sourceparts=-"
      -o "Dir::State=$apt_dir/state" -o "Dir::State::Lists=$apt_dir/state/lists"
      -o "Dir::Cache=$apt_dir/cache" -o "Dir::State::status=/var/lib/dpkg/status"
      -o "APT::Sandbox::User=root")
log "fetching etcd 3.5 (Debian trixie's etcd-server, etcd-client) into $dest"
apt-get "${opts[@]}" -qq update
(cd "$apt_dir/debs" && rm -f ./*.deb && apt-get "${opts[@]}" -qq download etcd-server etcd-client)
rm -rf "$dest.tmp" && mkdir -p "$dest.tmp"
for deb in "$apt_dir"/debs/*.deb; do dpkg-deb -x "$deb" "$dest.tmp"; done
[[ "$(version_of "$dest.tmp/usr/bin/etcd")" == "etcd Version: 3.5."* ]] || { echo "etcd 3.5 did not unpack" >&2; exit 1; }
rm -rf "$dest" && mv "$dest.tmp" "$dest"
log "ok: $(version_of "$dest/usr/bin/etcd" | sed -n 1p)"
