"""``lightplace bag-info run.mcap``: topics, types, counts, duration, steps, configurations
(the first and last few configurations; ``-v`` lists them all).

Prints on stdout the summary (path and size, ``TRUNCATED`` for a bag cut off by a crash,
messages and duration, steps, the recorded mission settings, the configurations, one line per
topic with its count and type) or with ``--json`` one object. Writes nothing. Exits 0, 1 for a
damaged bag (one line naming the file; ``--allow-truncated`` reads up to the last complete
chunk).
"""
from __future__ import annotations

import argparse
import json

from lightplace_ros.cli.console import abbreviated


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("bag", help="an .mcap bag")
    parser.add_argument("--json", action="store_true", help="one JSON object")
    parser.add_argument("--allow-truncated", action="store_true",
                        help="summarise a bag cut off by a crash up to its last complete chunk")


def run(args: argparse.Namespace) -> int:
    from lightplace_ros.bag.info import summarize
    info = summarize(args.bag, allow_truncated=args.allow_truncated)
    if args.json:
        print(json.dumps(info))
        return 0
    print(f"bag:       {info['path']} ({info['bytes'] / 1e6:.2f} MB"
          f"{'' if info['complete'] else ', TRUNCATED'})")
    print(f"messages:  {info['messages']} over {info['duration_s']:.2f} s")
    print(f"steps:     {'none recorded' if info['steps'] is None else info['steps']}")
    if info["mission"]:
        print("mission:   " + " ".join(f"{k}={v}" for k, v in info["mission"].items()))
    configs = [f"#{c['config_id']}@step {c['step']}" for c in info["configurations"]]
    listed = ", ".join(configs) if args.verbose else abbreviated(configs)
    print(f"configurations: {len(configs)}" + (f" ({listed})" if configs else ""))
    width = max([len(t) for t in info["topics"]] + [5])
    print(f"{'topic':<{width}}  {'count':>6}  type")
    for topic, t in info["topics"].items():
        print(f"{topic:<{width}}  {t['count']:>6}  {t['type']}")
    return 0
