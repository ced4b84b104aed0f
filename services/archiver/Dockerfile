# Build from the repository root: docker build -f services/archiver/Dockerfile .
FROM python:3.11-slim
ENV PYTHONDONTWRITEBYTECODE=1 PYTHONUNBUFFERED=1
WORKDIR /app
# The shared library first (its own cached layer), then the service.
COPY shared/pyproject.toml shared/pyproject.toml
COPY shared/src shared/src
RUN pip install --no-cache-dir ./shared
COPY services/archiver/pyproject.toml services/archiver/pyproject.toml
COPY services/archiver/src services/archiver/src
RUN pip install --no-cache-dir ./services/archiver
# The spool is a volume at /var/lib/msight/spool (see deploy/docker-compose.yml); writable by this user.
RUN mkdir -p /var/lib/msight/spool && chown 65532:65532 /var/lib/msight/spool
USER 65532:65532
HEALTHCHECK --interval=10s --timeout=5s --start-period=10s --retries=6 CMD ["msight-archiver", "--config", "/config/archiver.yaml", "--healthcheck"]
CMD ["msight-archiver", "--config", "/config/archiver.yaml"]
