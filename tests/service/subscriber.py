"""A client of ``lightest serve`` that knows only zenoh and the schema files (no lightest import).

Subscribes to ``lightest/<stream>/{lights,camera,plane}`` (or, with --query, asks their
queryables once), validates every JSON message against its schema and writes a JSON report:
{"lights": [[stream, frame], ...], "latency_ms": [...], "camera": n, "plane": n, "streams": [...],
"invalid": [error, ...], "replies": {key: message}}. Prints "ready" once subscribed.
"""

from __future__ import annotations

import argparse
import json
import sys
import threading
import time
from pathlib import Path

import jsonschema
import zenoh


def session_config(args: argparse.Namespace) -> zenoh.Config:
    config = zenoh.Config.from_file(str(args.config)) if args.config else zenoh.Config()
    config.insert_json5("mode", json.dumps(args.mode))
    config.insert_json5("connect/endpoints", json.dumps(args.connect))
    config.insert_json5("listen/endpoints", json.dumps(args.listen))
    config.insert_json5("scouting/multicast/enabled", "false")
    return config


def main() -> int:
    parser = argparse.ArgumentParser()
    parser.add_argument("--connect", nargs="+", required=True)
    parser.add_argument("--listen", nargs="*", default=[])
    parser.add_argument("--mode", default="peer")
    parser.add_argument("--config", type=Path, help="zenoh config under the options above")
    parser.add_argument("--stream", default="*", help="stream name, or * for every stream")
    parser.add_argument("--schemas", type=Path, required=True)
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--expect", type=int, default=0, help="stop after N lights messages")
    parser.add_argument(
        "--expect-frames", type=int, default=0, help="and after N JPEG frames (subscribes to them)"
    )
    parser.add_argument("--timeout", type=float, default=90.0)
    parser.add_argument("--query", action="store_true", help="query once instead")
    args = parser.parse_args()
    validators = {
        f"lightest/{name}/1": jsonschema.Draft202012Validator(
            json.loads((args.schemas / f"{name}.json").read_text(encoding="utf-8"))
        )
        for name in ("lights", "camera", "plane")
    }
    attachment_schema = jsonschema.Draft202012Validator(
        json.loads((args.schemas / "frame_attachment.json").read_text(encoding="utf-8"))
    )
    report: dict = {"lights": [], "latency_ms": [], "camera": 0, "plane": 0, "streams": []}
    report["frames"] = []
    report["invalid"], report["replies"] = [], {}
    lock, done = threading.Lock(), threading.Event()

    def check(key: str, encoding: str, payload: bytes) -> dict | None:
        try:
            message = json.loads(payload)
            if encoding != "application/json":
                raise ValueError(f"{key}: encoding {encoding}")
            validators[message["schema"]].validate(message)
            if not key.endswith("/" + message["schema"].split("/")[1]):
                raise ValueError(f"{key} carries {message['schema']}")
            if key.split("/")[1] != message["stream"]:
                raise ValueError(f"{key} carries stream {message['stream']}")
        except (ValueError, KeyError, jsonschema.ValidationError) as err:
            report["invalid"].append(f"{key}: {err}"[:300])
            return None
        return message

    def finished() -> bool:
        return len(report["lights"]) >= args.expect and len(report["frames"]) >= args.expect_frames

    def on_frame(sample: zenoh.Sample) -> None:
        key = str(sample.key_expr)
        with lock:
            try:
                if str(sample.encoding) != "image/jpeg":
                    raise ValueError(f"encoding {sample.encoding}")
                if not sample.payload.to_bytes().startswith(b"\xff\xd8"):
                    raise ValueError("payload is not a JPEG")
                if sample.attachment is None:
                    raise ValueError("no attachment")
                meta = json.loads(sample.attachment.to_bytes())
                attachment_schema.validate(meta)
            except (ValueError, jsonschema.ValidationError) as err:
                report["invalid"].append(f"{key}: {err}"[:300])
                return
            report["frames"].append([key.split("/")[1], meta["frame"]])
            if args.expect and finished():
                done.set()

    def on_sample(sample: zenoh.Sample) -> None:
        received = time.time()
        key = str(sample.key_expr)
        with lock:
            message = check(key, str(sample.encoding), sample.payload.to_bytes())
            if message is None:
                return
            kind = message["schema"].split("/")[1]
            report["streams"] = sorted({*report["streams"], message["stream"]})
            if kind == "lights":
                report["lights"].append([message["stream"], message["frame"]])
                report["latency_ms"].append(1e3 * (received - message["published_at"]))
                if args.expect and finished():
                    done.set()
            else:
                report[kind] += 1

    with zenoh.open(session_config(args)) as session:
        if args.query:
            for name in ("camera", "plane", "lights"):
                key = f"lightest/{args.stream}/{name}"
                for reply in session.get(key, timeout=args.timeout):
                    if reply.ok is not None:
                        sample = reply.ok
                        message = check(
                            str(sample.key_expr), str(sample.encoding), sample.payload.to_bytes()
                        )
                        report["replies"][str(sample.key_expr)] = message
        else:
            # lights last: --wait-subscriber waits for it, then serve puts camera and plane.
            subscribers = [
                session.declare_subscriber(f"lightest/{args.stream}/{name}", on_sample)
                for name in ("camera", "plane", "lights")
            ]
            if args.expect_frames:
                subscribers.append(
                    session.declare_subscriber(f"lightest/{args.stream}/frame", on_frame)
                )
            print("ready", flush=True)
            done.wait(args.timeout)
            for subscriber in subscribers:
                subscriber.undeclare()
    with lock:
        args.out.write_text(json.dumps(report), encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main())
