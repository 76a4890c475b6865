#!/bin/bash
# The image's steps without Docker (docs/DEPLOY.md, "What was verified"): a bare Debian 12
# (python:3.11-slim's base) with Debian's Python 3.11, the Dockerfile's builder RUN line, the
# final stage's user and /data, then - as that user - `eldercare --help`, the imports, and an
# alarm service with a router whose compose healthcheck exits 0 while it runs and 1 once stopped.
# Needs root, debootstrap and access to Debian's and PyPI's mirrors.  Usage: deploy/check-image.sh [DIR]
set -euo pipefail
cd "$(dirname "$0")/.."
R=${1:-$(mktemp -d /tmp/eldercare-image.XXXXXX)}
cleanup() { umount "$R/dev/shm" "$R/proc" 2>/dev/null || true; rm -rf --one-file-system "$R"; }
trap cleanup EXIT
debootstrap --variant=minbase --include=python3,python3-venv bookworm "$R" http://deb.debian.org/debian >/dev/null
mount -t proc proc "$R/proc"
mkdir -p "$R/dev/shm" && mount -t tmpfs -o size=64m,mode=1777 tmpfs "$R/dev/shm"   # Docker's default /dev/shm; Zenoh needs it
cp /etc/resolv.conf "$R/etc/resolv.conf"
mkdir -p "$R/etc/ssl/certs" && cp /etc/ssl/certs/ca-certificates.crt "$R/etc/ssl/certs/"  # trust what this host's pip trusts
mkdir -p "$R/src/deploy" "$R/config"
cp pyproject.toml README.md "$R/src/" && cp -r services "$R/src/" && cp deploy/install.sh "$R/src/deploy/"
find "$R/src" -name __pycache__ -prune -exec rm -rf {} +
# builder stage (the RUN line of deploy/Dockerfile)
chroot "$R" sh -c 'cd /src && PYTHON=python3.11 sh deploy/install.sh /opt/eldercare . && /opt/eldercare/bin/python -m pip uninstall --quiet --yes setuptools pip'
# final stage
chroot "$R" sh -c 'groupadd --system eldercare && useradd --system --gid eldercare --groups video --home-dir /home/eldercare --create-home eldercare && install -d -o eldercare -g eldercare /data'
chroot "$R" sh -c 'for t in gcc cc make pip pip3; do if command -v $t; then echo "build tool $t present"; exit 1; fi; done'
cp -r deploy/examples/. "$R/config/"
sed -i 's|connect: \[tcp/zenoh:7447\]|connect: [tcp/127.0.0.1:17547]|' "$R/config/site.yaml"
cat > "$R/tmp/run.sh" <<'RUN'
set -u
export PATH=/opt/eldercare/bin:$PATH PYTHONDONTWRITEBYTECODE=1 ELDERCARE_API_TOKEN=x
cd /home/eldercare && id
eldercare --help | head -1
python -c 'import cv2, numpy, zenoh, fastapi, uvicorn, twilio; print("imports ok: opencv", cv2.__version__, "numpy", numpy.__version__)'
health() { python -c 'import urllib.request as u; u.urlopen("http://127.0.0.1:18300/readyz", timeout=4)' 2>/dev/null; }
eldercare router --listen tcp/127.0.0.1:17547 >/tmp/router.log 2>&1 & router=$!
eldercare alarm --site /config/site.yaml --host 0.0.0.0 --port 18300 --data-dir /data >/tmp/alarm.log 2>&1 & alarm=$!
for _ in $(seq 120); do health && break; sleep 0.5; done
health; up=$?
kill -TERM $alarm; wait $alarm
health; down=$?
kill -TERM $router; wait $router
ls /data
echo "healthcheck while running: $up, after stop: $down"
[ $up -eq 0 ] && [ $down -ne 0 ]
RUN
chroot "$R" su -s /bin/sh eldercare -c 'sh /tmp/run.sh'
echo "image steps OK ($(du -sh "$R/opt/eldercare" | cut -f1) environment)"
