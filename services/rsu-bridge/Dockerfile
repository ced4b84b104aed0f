# Build from the repository root: docker build -f services/rsu-bridge/Dockerfile .
FROM python:3.11-slim
ENV PYTHONDONTWRITEBYTECODE=1 PYTHONUNBUFFERED=1
WORKDIR /app
# Dependencies first (cached layer): the shared library, then the service.
COPY shared/pyproject.toml shared/pyproject.toml
COPY shared/src shared/src
RUN pip install --no-cache-dir ./shared
COPY services/rsu-bridge/pyproject.toml services/rsu-bridge/pyproject.toml
COPY services/rsu-bridge/src services/rsu-bridge/src
RUN pip install --no-cache-dir ./services/rsu-bridge \
 && python -c "from msight_rsu_bridge import codec; codec.warm_up()"
USER 65532:65532
# RSUs are reached over UDP (Immediate Forward, port 1516 by default); nothing listens here.
HEALTHCHECK --interval=10s --timeout=5s --retries=6 CMD ["msight-rsu-bridge", "--config", "/config/rsu-bridge.yaml", "--healthcheck"]
CMD ["msight-rsu-bridge", "--config", "/config/rsu-bridge.yaml"]
