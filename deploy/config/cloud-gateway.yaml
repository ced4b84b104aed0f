# Secrets (S3 keys) come from the environment: see deploy/.env.example.
zenoh: {mode: client, connect: ["tcp/zenoh-cloud:7447"], auth: {user: gateway}}  # password from the environment
http: {host: 0.0.0.0, port: 8080}
s3: {endpoint: "http://seaweedfs:8333", access_key: "", secret_key: "", bucket: msight-raw}
spool_dir: /var/lib/msight/spool
# SHA-256 of each edge device's key, bound to its site (printf %s KEY | sha256sum).
edge_keys:
  - {site: state-ellsworth, key_sha256: "0000000000000000000000000000000000000000000000000000000000000000"}
reader_keys_sha256: []
