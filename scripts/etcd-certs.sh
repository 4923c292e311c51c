#!/usr/bin/env bash
# Certificates for etcd over TLS, made with Debian's openssl: a CA, a server certificate
# for 127.0.0.1 and localhost, and a client certificate (for etcd's --client-cert-auth).
# Usage: scripts/etcd-certs.sh DIR [CLIENT_NAME]. Writes DIR/{ca,server,client}.{pem,key};
# keys readable by their owner only.
set -euo pipefail
dir=${1:?usage: scripts/etcd-certs.sh DIR [CLIENT_NAME]}
client=${2:-leaseway}
mkdir -p "$dir"
umask 077
cd "$dir"
openssl req -x509 -newkey rsa:2048 -nodes -days 365 -subj "/CN=leaseway etcd CA" \
  -keyout ca.key -out ca.pem 2>/dev/null
make() { # name CN extfile-lines
  openssl req -newkey rsa:2048 -nodes -subj "/CN=$2" -keyout "$1.key" -out "$1.csr" 2>/dev/null
  printf '%s\n' "$3" >"$1.ext"
  openssl x509 -req -in "$1.csr" -CA ca.pem -CAkey ca.key -CAcreateserial -days 365 \
    -extfile "$1.ext" -out "$1.pem" 2>/dev/null
  rm -f "$1.csr" "$1.ext"
}
make server localhost "subjectAltName=IP:127.0.0.1,DNS:localhost
extendedKeyUsage=serverAuth,clientAuth"
make client "$client" "extendedKeyUsage=clientAuth"
chmod 644 ca.pem server.pem client.pem
echo "etcd-certs: $dir/{ca,server,client}.pem and .key"
