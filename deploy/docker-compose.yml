# The same stack as `msight up`, one container per part. Build context is the repository root.
#   cp deploy/.env.example deploy/.env   # then put real secrets in deploy/.env (never commit it)
#   docker compose -f deploy/docker-compose.yml --env-file deploy/.env up
# The two buckets are made by the one-shot `seaweedfs-buckets` (the services' own S3 identities may
# not create them; `msight up` does it with its admin identity): the cloud services start after it.
# Settings come from the YAML files in deploy/config (mounted read-only at /config); secrets come
# from deploy/.env by variable substitution, and each container receives only its own secrets as
# MSIGHT_<SERVICE>_<FIELD> variables (nested with __). No secret is written in this file.
x-service: &service
  restart: unless-stopped
  volumes:
    - ./config:/config:ro

services:
  zenoh-edge:
    image: eclipse/zenoh:1.10.2
    command: ["--no-multicast-scouting", "-l", "tcp/0.0.0.0:7447", "--rest-http-port", "8000"]
    healthcheck:
      test: ["CMD-SHELL", "wget -q -O- http://127.0.0.1:8000/@/local/router >/dev/null || exit 1"]
      interval: 5s
      timeout: 3s
      retries: 12
    restart: unless-stopped

  zenoh-cloud:
    image: eclipse/zenoh:1.10.2
    # Access control and user/password auth (deploy/zenoh/cloud-router.json5); the users file
    # config/zenoh-users.txt holds the passwords (from zenoh/zenoh-users.example.txt; never committed).
    command: ["--no-multicast-scouting", "-l", "tcp/0.0.0.0:7447", "--rest-http-port", "8000", "-c", "/zenoh/cloud-router.json5"]
    volumes:
      - ./zenoh:/zenoh:ro
      - ./config:/config:ro
    healthcheck:
      test: ["CMD-SHELL", "wget -q -O- http://127.0.0.1:8000/@/local/router >/dev/null || exit 1"]
      interval: 5s
      timeout: 3s
      retries: 12
    restart: unless-stopped

  seaweedfs:
    image: chrislusf/seaweedfs:4.48
    command: ["mini", "-dir=/data", "-s3.config=/etc/seaweedfs/s3.json", "-webdav=false", "-admin.ui=false", "-master.telemetry=false"]
    volumes:
      - seaweed-data:/data
      - ./config/s3.json:/etc/seaweedfs/s3.json:ro  # config/s3.json.example with the keys of .env
    healthcheck:
      test: ["CMD-SHELL", "wget -q -O- http://127.0.0.1:8333/healthz >/dev/null || exit 1"]
      interval: 5s
      timeout: 3s
      retries: 24
    restart: unless-stopped

  # One-shot at every start: creates the buckets that are missing (weed shell, which needs no S3
  # identity). It shares seaweedfs's network, so the master and filer are on its loopback.
  seaweedfs-buckets:
    image: chrislusf/seaweedfs:4.48
    network_mode: "service:seaweedfs"
    entrypoint: ["/bin/sh", "-c"]
    command:
      - >-
        shell() { timeout 60 weed shell -master=127.0.0.1:9333 -filer=127.0.0.1:8888; };
        have=$$(echo s3.bucket.list | shell) || exit 1;
        for b in msight-raw msight-trajectories; do
        echo "$$have" | grep -q "^ *$$b[[:space:]]" || echo "s3.bucket.create -name $$b" | shell || exit 1;
        done
    depends_on:
      seaweedfs: {condition: service_healthy}
    restart: "no"

  cloud-gateway:
    <<: *service
    build: {context: .., dockerfile: services/cloud-gateway/Dockerfile}
    command: ["msight-cloud-gateway", "--config", "/config/cloud-gateway.yaml"]
    environment:
      MSIGHT_CLOUD_GATEWAY_S3__ACCESS_KEY: ${GATEWAY_S3_ACCESS_KEY:?set in deploy/.env}
      MSIGHT_CLOUD_GATEWAY_S3__SECRET_KEY: ${GATEWAY_S3_SECRET_KEY:?set in deploy/.env}
      MSIGHT_CLOUD_GATEWAY_ZENOH__AUTH__PASSWORD: ${GATEWAY_ZENOH_PASSWORD:?set in deploy/.env}
    ports: ["8080:8080"]
    volumes:
      - ./config:/config:ro
      - gateway-spool:/var/lib/msight/spool
    depends_on:
      zenoh-cloud: {condition: service_healthy}
      seaweedfs-buckets: {condition: service_completed_successfully}
    healthcheck:
      test: ["CMD", "python", "-c", "import urllib.request,sys; sys.exit(urllib.request.urlopen('http://127.0.0.1:8080/healthz').status != 200)"]
      interval: 5s
      timeout: 3s
      retries: 12

  archiver:
    <<: *service
    build: {context: .., dockerfile: services/archiver/Dockerfile}
    command: ["msight-archiver", "--config", "/config/archiver.yaml"]
    environment:
      MSIGHT_ARCHIVER_S3__ACCESS_KEY: ${ARCHIVER_S3_ACCESS_KEY:?set in deploy/.env}
      MSIGHT_ARCHIVER_S3__SECRET_KEY: ${ARCHIVER_S3_SECRET_KEY:?set in deploy/.env}
      MSIGHT_ARCHIVER_ZENOH__AUTH__PASSWORD: ${ARCHIVER_ZENOH_PASSWORD:?set in deploy/.env}
    volumes:
      - ./config:/config:ro
      - archiver-spool:/var/lib/msight/spool
    depends_on:
      zenoh-cloud: {condition: service_healthy}
      seaweedfs-buckets: {condition: service_completed_successfully}
    healthcheck:
      test: ["CMD", "msight-archiver", "--config", "/config/archiver.yaml", "--healthcheck"]
      interval: 10s
      timeout: 5s
      retries: 6

  trajectory-api:
    <<: *service
    build: {context: .., dockerfile: services/trajectory-api/Dockerfile}
    command: ["msight-trajectory-api", "--config", "/config/trajectory-api.yaml"]
    environment:
      MSIGHT_TRAJECTORY_API_S3__ACCESS_KEY: ${TRAJECTORY_API_S3_ACCESS_KEY:?set in deploy/.env}
      MSIGHT_TRAJECTORY_API_S3__SECRET_KEY: ${TRAJECTORY_API_S3_SECRET_KEY:?set in deploy/.env}
    ports: ["8081:8081"]
    depends_on:
      seaweedfs-buckets: {condition: service_completed_successfully}
    healthcheck:
      test: ["CMD", "python", "-c", "import urllib.request,sys; sys.exit(urllib.request.urlopen('http://127.0.0.1:8081/healthz').status != 200)"]
      interval: 5s
      timeout: 3s
      retries: 12

  rsu-bridge:
    <<: *service
    build: {context: .., dockerfile: services/rsu-bridge/Dockerfile}
    command: ["msight-rsu-bridge", "--config", "/config/rsu-bridge.yaml"]
    volumes:
      - ./config:/config:ro
      - ../sites:/sites:ro
    depends_on:
      zenoh-edge: {condition: service_healthy}
      rsu-emulator: {condition: service_healthy}
    healthcheck:
      test: ["CMD", "msight-rsu-bridge", "--config", "/config/rsu-bridge.yaml", "--healthcheck"]
      interval: 10s
      timeout: 5s
      retries: 6

  # Stands in for the roadside unit until a real one is configured in deploy/config/rsu-bridge.yaml.
  rsu-emulator:
    build: {context: .., dockerfile: services/rsu-bridge/Dockerfile}
    command: ["python", "-m", "msight_rsu_bridge.emulator", "--listen", "0.0.0.0:1516", "--forward", "127.0.0.1:46800"]
    healthcheck:
      test: ["CMD-SHELL", "grep -q ':05EC ' /proc/net/udp || exit 1"]
      interval: 10s
      timeout: 3s
      retries: 6
    restart: unless-stopped

  edge-perception:
    <<: *service
    build: {context: .., dockerfile: services/edge-perception/Dockerfile}
    command: ["msight-edge-perception", "--config", "/config/edge-perception.yaml"]
    environment:
      MSIGHT_EDGE_PERCEPTION_GATEWAY__API_KEY: ${EDGE_INGEST_KEY:?set in deploy/.env}
    volumes:
      - ./config:/config:ro
      - ../sites:/sites:ro
      - ../../shared/real-site:/shared/real-site:ro  # the site file's sources: /sites/<site>/../../../shared/real-site
      - edge-spool:/var/lib/msight/spool
    depends_on:
      zenoh-edge: {condition: service_healthy}
      cloud-gateway: {condition: service_healthy}
    healthcheck:
      test: ["CMD", "msight-edge-perception", "--config", "/config/edge-perception.yaml", "--healthcheck"]
      interval: 10s
      timeout: 5s
      retries: 6

volumes:
  seaweed-data:
  gateway-spool:
  archiver-spool:
  edge-spool:
