# Build from the repository root: docker build -f services/edge-perception/Dockerfile .
FROM python:3.11-slim
ENV PYTHONDONTWRITEBYTECODE=1 PYTHONUNBUFFERED=1
WORKDIR /app
# Dependencies first (cached layer), then the source.
COPY shared/pyproject.toml shared/pyproject.toml
COPY services/edge-perception/pyproject.toml services/edge-perception/pyproject.toml
COPY shared/src shared/src
RUN pip install --no-cache-dir ./shared
COPY services/edge-perception/src services/edge-perception/src
RUN pip install --no-cache-dir ./services/edge-perception
# The uplink spool is a volume at /var/lib/msight/spool (see deploy/docker-compose.yml); writable by this user.
RUN mkdir -p /var/lib/msight/spool && chown 65532:65532 /var/lib/msight/spool
USER 65532:65532
HEALTHCHECK --interval=10s --timeout=5s --retries=6 CMD ["msight-edge-perception", "--config", "/config/edge-perception.yaml", "--healthcheck"]
CMD ["msight-edge-perception", "--config", "/config/edge-perception.yaml"]
