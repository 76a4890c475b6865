#!/bin/sh
# Fill deploy/wheels/ with every wheel the image installs, for a build without PyPI:
#   deploy/wheels.sh [PYTHON]      # PYTHON: a Python 3.11 with pip (default python3.11)
#   docker build -f deploy/Dockerfile --build-arg PIP_NO_INDEX=1 ...
# The wheels are for this machine's platform (Linux x86-64 here) and CPython 3.11: build the image
# on the same architecture. eldercare itself is not among them: the builder installs it from source.
set -eu
cd "$(dirname "$0")/.."
python=${1:-python3.11}
out=deploy/wheels
"$python" -c 'import sys; sys.exit(sys.version_info[:2] != (3, 11))' || { echo "$0: $python is not Python 3.11 (the image's)" >&2; exit 1; }
find "$out" -name '*.whl' -delete
# the dependencies of the project, and the build backend pyproject.toml names for `pip install .`
"$python" -m pip wheel --quiet --disable-pip-version-check --wheel-dir "$out" . $("$python" -c '
import tomllib; print(*tomllib.load(open("pyproject.toml", "rb"))["build-system"]["requires"])')
rm -f "$out"/eldercare-*.whl
echo "$out: $(find "$out" -name '*.whl' | wc -l) wheels, $(du -sh "$out" | cut -f1)" >&2
