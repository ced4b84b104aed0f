"""``msight gateway hash-key``: make an API key and the hash that goes into the gateway config."""

from __future__ import annotations

import argparse
import sys


def register_hash_key(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("key", nargs="?", help="the key to hash; a new random key when omitted")
    parser.set_defaults(handler=_hash_key)


def _hash_key(args: argparse.Namespace) -> int:
    from msight_cloud_gateway.auth import hash_key, new_key

    key = args.key or new_key()
    sys.stdout.write(f"key: {key}\nkey_sha256: {hash_key(key)}\n")
    return 0
