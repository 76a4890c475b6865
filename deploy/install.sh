#!/bin/sh
# Install eldercare into a virtual environment: the one install step shared by the Makefile
# (and so CI: .ci/run -> make test) and the image (deploy/Dockerfile).
#
#   deploy/install.sh VENV PIP-INSTALL-ARGS...
#   PYTHON=python3.11 deploy/install.sh .venv -e '.[test]'     # make venv / make test
#   PYTHON=python3.11 deploy/install.sh /opt/eldercare .       # the image's builder stage
set -eu
if [ $# -lt 2 ]; then
  echo "usage: $0 VENV PIP-INSTALL-ARGS..." >&2
  exit 2
fi
venv=$1
shift
python=${PYTHON:-python3.11}
command -v "$python" >/dev/null 2>&1 || { echo "eldercare needs Python 3.11 ($python not found; set PYTHON=...)" >&2; exit 1; }
test -x "$venv/bin/python" || "$python" -m venv "$venv"
"$venv/bin/python" -m pip install --quiet --upgrade pip
"$venv/bin/python" -m pip install --quiet "$@"
