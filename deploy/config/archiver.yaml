zenoh: {mode: client, connect: ["tcp/zenoh-cloud:7447"], auth: {user: archiver}}  # password from the environment
s3: {endpoint: "http://seaweedfs:8333", access_key: "", secret_key: "", bucket: msight-trajectories}
spool_dir: /var/lib/msight/spool
