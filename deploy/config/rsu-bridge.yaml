site: /sites/state-ellsworth/site.yaml
zenoh: {mode: client, connect: ["tcp/zenoh-edge:7447"]}
# The RSU(s) to hand messages to (RSU 4.1 Immediate Forward over UDP); the emulator by default.
rsus: [{name: rsu-emulator, host: rsu-emulator, port: 1516}]
