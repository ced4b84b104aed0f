site: /sites/state-ellsworth/site.yaml
zenoh: {mode: client, connect: ["tcp/zenoh-edge:7447"]}
