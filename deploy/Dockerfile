# One image for every eldercare service (capture, tracker, alarm, notify): the compose file
# picks the service by its command, e.g. `eldercare capture --site /config/site.yaml ...`.
#
#   docker build -f deploy/Dockerfile -t eldercare:0.1.0 .
#
# No HEALTHCHECK here: the compose file defines one per service against its own /readyz port.

# --- builder: the virtual environment, installed by the same script as `make venv` and CI ---
FROM python:3.11-slim AS builder
WORKDIR /src
COPY pyproject.toml README.md LICENSE ./
COPY services ./services
COPY deploy/install.sh ./deploy/install.sh
RUN PYTHON=python3.11 sh deploy/install.sh /opt/eldercare . \
 && /opt/eldercare/bin/python -m pip uninstall --quiet --yes setuptools pip

# --- final: slim Python, the environment, a user without privileges; no compilers, no pip ---
FROM python:3.11-slim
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
EXPOSE 8100 8200 8300 8400
ENTRYPOINT ["eldercare"]
CMD ["--help"]
