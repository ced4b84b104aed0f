http: {host: 0.0.0.0, port: 8081}
s3: {endpoint: "http://seaweedfs:8333", access_key: "", secret_key: "", bucket: msight-trajectories}
