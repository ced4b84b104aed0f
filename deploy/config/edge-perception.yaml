site: /sites/state-ellsworth/site.yaml
zenoh: {mode: client, connect: ["tcp/zenoh-edge:7447"]}
gateway: {url: "http://cloud-gateway:8080", api_key: "set-by-environment-0000", spool_dir: /var/lib/msight/spool}
data_root: /shared/real-site  # alignment reference images
