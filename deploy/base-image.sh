#!/bin/sh
# A local stand-in for python:3.11-slim, for machines that reach Debian's mirror but no image
# registry (the eldercare CI): a minimal Debian 12 "bookworm" with Debian's Python 3.11,
# imported into the Docker engine as IMAGE.  Build eldercare on it with
#
#   deploy/base-image.sh eldercare-base:bookworm
#   docker build -f deploy/Dockerfile --build-arg BASE=eldercare-base:bookworm -t eldercare:0.1.0 .
#
# Needs root (debootstrap) and http://deb.debian.org (or MIRROR=...).  Users with a registry keep
# the Dockerfile's default, python:3.11-slim; tests/docker calls this when its image is missing.
set -eu
image=${1:?usage: deploy/base-image.sh IMAGE[:TAG]}
mirror=${MIRROR:-http://deb.debian.org/debian}
command -v debootstrap >/dev/null 2>&1 || { echo "deploy/base-image.sh needs debootstrap (apt-get install debootstrap)" >&2; exit 1; }
root=$(mktemp -d /var/tmp/eldercare-base.XXXXXX)
trap 'rm -rf --one-file-system "$root"' EXIT
# minbase: dpkg, apt and the essential packages (passwd's useradd included); python3 is bookworm's
# Python 3.11 with its standard library (ssl, sqlite3), python3-venv the ensurepip wheels of `-m venv`.
debootstrap --variant=minbase --include=python3,python3-venv,ca-certificates bookworm "$root" "$mirror" >&2 \
  || { cat "$root/debootstrap/debootstrap.log" >&2 2>/dev/null; exit 1; }
# what python:3.11-slim has and the Dockerfile relies on: `python3.11` on the PATH, UTF-8
chroot "$root" sh -c 'python3.11 -c "import ssl, sqlite3, venv, ensurepip"'
rm -rf "$root"/var/cache/apt/archives/*.deb "$root"/var/lib/apt/lists/* "$root"/usr/share/doc/* \
       "$root"/usr/share/man/* "$root"/usr/share/locale/* "$root"/var/log/* "$root"/tmp/* "$root"/root/.cache
: > "$root/etc/resolv.conf"; : > "$root/etc/hostname"   # Docker writes its own
tar -C "$root" --numeric-owner -c . | docker import \
  --change 'ENV LANG=C.UTF-8' --change 'ENV PATH=/usr/local/sbin:/usr/local/bin:/usr/sbin:/usr/bin:/sbin:/bin' \
  --change 'CMD ["python3.11"]' \
  --message "debootstrap --variant=minbase bookworm + python3.11 (deploy/base-image.sh)" - "$image" >/dev/null
echo "$image: $(docker image inspect --format '{{.Size}}' "$image" | awk '{printf "%.0f MB", $1/1e6}')" >&2
