"""Fingerprint the shipped scenarios' logs: the SHA-256 of their message payloads, per topic.

    python tools/payload_hashes.py --out hashes.json [--duration 20] [--scenarios a.yaml ...]
    python tools/payload_hashes.py --compare before.json after.json [--new-topics REGEX]

A refactor that must not change behaviour records the fingerprints before it moves anything and
compares them after: each scenario runs in both modes, and each topic's digest covers its
messages' log times and payload hashes in order (the determinism test's hash). The comparison
prints every (scenario, mode, topic) whose digest changed and exits 1 if any did. A change that
adds a topic on purpose names it with ``--new-topics``: a topic AFTER has and BEFORE lacks
whose name matches the regular expression in full is listed as new, not as a difference.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import re
import sys
import tempfile
from pathlib import Path

import orjson
from mcap.reader import make_reader

from snakeform.commands.args import key_value
from snakeform.config import load_scenario
from snakeform.log.reader import decode_payload
from snakeform.log.schemas.catalogue import MESSAGE_ENCODING
from snakeform.sim import RunOptions, run

MODES = ("kinematic", "dynamic")
MAX_DEFAULT_FOLLOWERS = 20


def topic_digests(path: Path) -> dict[str, str]:
    """{topic: sha256 over (log_time, sha256(payload)) of its messages, in log order}.

    A JSON payload is hashed as its bytes; any other (the protobuf scans) as the orjson bytes
    of its decoded form (snakeform.log.reader.decode_payload), so that its digest follows the
    values it holds and not how an encoder lays them out."""
    digests: dict[str, hashlib._Hash] = {}
    with open(path, "rb") as f:
        for schema, channel, msg in make_reader(f).iter_messages(log_time_order=False):
            h = digests.setdefault(channel.topic, hashlib.sha256())
            data = msg.data
            if channel.message_encoding != MESSAGE_ENCODING:
                name, schema_data = (schema.name, schema.data) if schema else ("", b"")
                doc = decode_payload(channel.message_encoding, name, schema_data, data)
                data = orjson.dumps(doc)
            h.update(f"{msg.log_time}:{hashlib.sha256(data).hexdigest()}\n".encode())
    return {t: h.hexdigest() for t, h in sorted(digests.items())}


def default_scenarios(max_followers: int = MAX_DEFAULT_FOLLOWERS) -> list[Path]:
    """The shipped scenarios a default recording covers: all but the long chains (hall_100's
    100 robots would take minutes per mode; name them with --scenarios)."""
    return [
        p
        for p in sorted(Path("scenarios").glob("*.yaml"))
        if load_scenario(p).formation.followers <= max_followers
    ]


def record(scenarios: list[Path], duration_s: float, overrides: dict | None = None) -> dict:
    out: dict[str, dict[str, dict[str, str]]] = {}
    with tempfile.TemporaryDirectory() as tmp:
        for sc_path in scenarios:
            for mode in MODES:
                sc = load_scenario(
                    sc_path, {**(overrides or {}), "duration_s": duration_s, "mode": mode}
                )
                log = Path(tmp) / f"{sc_path.stem}-{mode}.mcap"
                run(sc, RunOptions(out=log))
                out.setdefault(sc_path.name, {})[mode] = topic_digests(log)
                print(f"{sc_path.name} {mode}: {len(out[sc_path.name][mode])} topics", flush=True)
    return out


def compare(
    before: dict, after: dict, new_topics: str | None = None
) -> tuple[list[str], list[str]]:
    """(differences, new topics): every (scenario, mode, topic) whose digest changed, and those
    only AFTER has whose topic matches ``new_topics`` in full (None: no topic may be new)."""
    diffs, new = [], []
    allowed = re.compile(new_topics) if new_topics is not None else None
    for sc in sorted(set(before) | set(after)):
        for mode in MODES:
            a = before.get(sc, {}).get(mode, {})
            b = after.get(sc, {}).get(mode, {})
            for topic in sorted(set(a) | set(b)):
                if a.get(topic) == b.get(topic):
                    continue
                line = f"{sc} {mode} {topic}: {a.get(topic)} -> {b.get(topic)}"
                if topic not in a and allowed is not None and allowed.fullmatch(topic):
                    new.append(line)
                else:
                    diffs.append(line)
    return diffs, new


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path)
    ap.add_argument("--duration", type=float, default=20.0)
    ap.add_argument("--scenarios", type=Path, nargs="+")
    ap.add_argument("--compare", type=Path, nargs=2, metavar=("BEFORE", "AFTER"))
    ap.add_argument(
        "--new-topics",
        metavar="REGEX",
        help="with --compare: topics only AFTER has that match REGEX in full are new, not changed",
    )
    ap.add_argument(
        "--set",
        type=key_value,
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="a dotted scenario override for every run (VALUE read as YAML), repeatable",
    )
    args = ap.parse_args()
    if args.compare:
        before, after = (json.loads(p.read_text()) for p in args.compare)
        diffs, new = compare(before, after, args.new_topics)
        for line in new:
            print(f"new: {line}")
        print("\n".join(diffs) if diffs else "identical" + (" (but the new topics)" if new else ""))
        return 1 if diffs else 0
    if args.out is None:
        ap.error("--out is required to record")
    if args.out.exists():
        ap.error(f"{args.out} exists")
    scenarios = args.scenarios or default_scenarios()
    hashes = record(scenarios, args.duration, dict(args.set))
    args.out.write_text(json.dumps(hashes, indent=1) + "\n")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
