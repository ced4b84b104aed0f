# Build from the repository root: docker build -f services/trajectory-api/Dockerfile .
FROM python:3.11-slim
ENV PYTHONDONTWRITEBYTECODE=1 PYTHONUNBUFFERED=1
WORKDIR /app
# The shared library first (its own cached layer), then the service.
COPY shared/pyproject.toml shared/pyproject.toml
COPY shared/src shared/src
RUN pip install --no-cache-dir ./shared
COPY services/trajectory-api/pyproject.toml services/trajectory-api/pyproject.toml
COPY services/trajectory-api/src services/trajectory-api/src
RUN pip install --no-cache-dir ./services/trajectory-api
USER 65532:65532
HEALTHCHECK --interval=10s --timeout=5s --start-period=10s --retries=6 CMD ["msight-trajectory-api", "--config", "/config/trajectory-api.yaml", "--healthcheck"]
CMD ["msight-trajectory-api", "--config", "/config/trajectory-api.yaml"]
