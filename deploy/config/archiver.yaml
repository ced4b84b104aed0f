zenoh: {mode: client, connect: ["tcp/zenoh-cloud:7447"]}
s3: {endpoint: "http://seaweedfs:8333", access_key: "", secret_key: "", bucket: msight-trajectories}
spool_dir: /var/lib/msight/spool
