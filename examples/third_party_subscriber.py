"""A third party's subscriber to MSight's live vehicle lists on the cloud zenoh router.

Key expressions (all JSON ``VehicleList``, see shared/src/msight_shared/contracts.py):

    msight/cloud/sites/<site>/vehicles   every list the gateway accepted for <site>, ~2.5 Hz
    msight/cloud/sites/*/vehicles        the same for every site
    msight/cloud/alive/<service>         liveliness tokens of the cloud services (who is up)

Third-party users may subscribe to these and publish nothing (deploy/zenoh/cloud-router.json5).
Example:

    python examples/third_party_subscriber.py --connect tcp/127.0.0.1:7448 \
        --user partner-1 --password "$PARTNER_PASSWORD" --site state-ellsworth --count 10
"""

from __future__ import annotations

import argparse
import os
import queue
import sys
import time

from msight_shared import keys
from msight_shared.contracts import VehicleList
from msight_shared.zenoh_config import ZenohSettings, ZenohUser, open_session


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--connect", required=True, help="cloud router endpoint, e.g. tcp/127.0.0.1:7448")
    parser.add_argument("--user", required=True)
    parser.add_argument("--password", default=os.environ.get("MSIGHT_ZENOH_PASSWORD"), help="or MSIGHT_ZENOH_PASSWORD")
    parser.add_argument("--site", default=None, help="one site id; all sites when omitted")
    parser.add_argument("--count", type=int, default=0, help="stop after this many lists (0: run until --seconds)")
    parser.add_argument("--seconds", type=float, default=60.0, help="stop after this long")
    args = parser.parse_args(argv)
    if not args.password:
        parser.error("give --password or set MSIGHT_ZENOH_PASSWORD")

    key = keys.cloud_vehicles(args.site) if args.site else keys.cloud_vehicles_all()
    settings = ZenohSettings(
        mode="client", connect=[args.connect], auth=ZenohUser(user=args.user, password=args.password)
    )
    inbox: queue.Queue[bytes] = queue.Queue()
    received = 0
    with open_session(settings) as session:
        session.declare_subscriber(key, lambda sample: inbox.put(sample.payload.to_bytes()))
        sys.stdout.write(f"subscribed to {key}\n")
        sys.stdout.flush()
        deadline = time.monotonic() + args.seconds
        while time.monotonic() < deadline and (args.count == 0 or received < args.count):
            try:
                payload = inbox.get(timeout=0.2)
            except queue.Empty:
                continue
            try:
                vl = VehicleList.from_wire(payload)
            except ValueError as exc:  # pydantic.ValidationError is a ValueError
                sys.stderr.write(f"skipping a malformed list: {exc}\n")
                continue
            received += 1
            age_ms = (time.time_ns() - vl.capture_time_ns) / 1e6
            sys.stdout.write(f"{vl.site_id} seq={vl.seq} objects={len(vl.objects)} age_ms={age_ms:.0f}\n")
            sys.stdout.flush()
    return 0 if args.count == 0 or received >= args.count else 1


if __name__ == "__main__":
    sys.exit(main())
