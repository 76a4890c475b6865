# One image for every eldercare service (router, capture, tracker, alarm, notify): the compose
# file picks the service by its command, e.g. `eldercare capture --site /config/site.yaml ...`.
#
#   docker build -f deploy/Dockerfile -t eldercare:0.1.0 .
#
# Without a registry or without PyPI (docs/DEPLOY.md, "Building without a registry"):
#   deploy/base-image.sh eldercare-base:bookworm          # Debian 12 + its Python 3.11, no pull
#   deploy/wheels.sh                                      # every wheel the image needs, into deploy/wheels/
#   docker build -f deploy/Dockerfile --build-arg BASE=eldercare-base:bookworm \
#     --build-arg PIP_NO_INDEX=1 -t eldercare:0.1.0 .
#
# No HEALTHCHECK here: the compose file defines one per service against its own port.

# the base of both stages: python:3.11-slim (Debian 12) or any Debian 12 with python3.11 and its venv module
ARG BASE=python:3.11-slim

# --- builder: the virtual environment, installed by the same script as `make venv` and CI ---
FROM ${BASE} AS builder
# the builder is left behind as an untagged image: docker image prune --filter label=org.eldercare.stage=builder
LABEL org.eldercare.stage=builder
# PIP_NO_INDEX=1: install only from deploy/wheels/ (deploy/wheels.sh), never from PyPI
ARG PIP_NO_INDEX=0
WORKDIR /src
COPY pyproject.toml README.md LICENSE ./
COPY services ./services
COPY deploy/install.sh ./deploy/install.sh
COPY deploy/wheels ./deploy/wheels
RUN PIP_FIND_LINKS=/src/deploy/wheels PIP_NO_CACHE_DIR=1 PIP_DISABLE_PIP_VERSION_CHECK=1 PIP_NO_INDEX=$PIP_NO_INDEX \
    PYTHON=python3.11 sh deploy/install.sh /opt/eldercare . \
 && /opt/eldercare/bin/python -m pip uninstall --quiet --yes setuptools pip \
 && find /opt/eldercare -name __pycache__ -prune -exec rm -rf {} +

# --- final: the base's Python, the environment, a user without privileges; no compilers, no pip ---
FROM ${BASE}
RUN groupadd --system eldercare \
 && useradd --system --gid eldercare --groups video --home-dir /home/eldercare --create-home eldercare \
 && install -d -o eldercare -g eldercare /data
COPY --from=builder /opt/eldercare /opt/eldercare
ENV PATH=/opt/eldercare/bin:$PATH \
    PYTHONUNBUFFERED=1 \
    PYTHONDONTWRITEBYTECODE=1 \
    ELDERCARE_SECRETS_DIR=/run/secrets
USER eldercare
WORKDIR /home/eldercare
EXPOSE 7447 8100 8200 8300 8400
ENTRYPOINT ["eldercare"]
CMD ["--help"]
