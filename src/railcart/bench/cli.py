"""``railcart bench`` / ``python benchmarks/bench.py``: run the measurements, print the tables."""

from __future__ import annotations

import argparse
import json
import os
import sys


def main(argv: list[str] | None = None) -> int:
    from .harness import load_average

    ap = argparse.ArgumentParser(prog="railcart bench",
                                 description="Benchmarks: what one doStep and one co-simulation cost "
                                             "(railcart.bench; results in benchmarks/RESULTS.md)")
    ap.add_argument("--quick", action="store_true",
                    help="short runs (0.5 s simulated, memory 0.5 s against 2 s): a smoke test, "
                         "not the figures")
    ap.add_argument("--fmu-dir", help="RailCart.fmu and MotorCharacteristic.fmu to measure "
                                      "(default: build/ when up to date, else built into a temporary folder)")
    ap.add_argument("--json", help="also write the figures as JSON to this file")
    ap.add_argument("--overwrite", action="store_true",
                    help="replace the --json file even if it is not a JSON file railcart wrote")
    ap.add_argument("--child", help=argparse.SUPPRESS)  # a measurement in a fresh process (JSON spec)
    ap.add_argument("--memory-child", help=argparse.SUPPRESS)  # (as before: t_end,h,interval)
    args = ap.parse_args(argv)
    if args.child or args.memory_child:
        from .measure import child

        if args.child:
            spec = json.loads(args.child)
        else:
            t_end, h, interval = (float(x) for x in args.memory_child.split(","))
            spec = {"kind": "memory", "t_end": t_end, "h": h, "interval": interval or None,
                    "fmu_dir": args.fmu_dir}
        print(json.dumps(child(spec)))
        return 0
    from .measure import Config, measure
    from .report import header, table

    if args.json:  # before hours of measuring: railcart.files' rules for the JSON file
        from pathlib import Path

        from railcart.files import check_outputs

        json_file = Path(args.json)
        check_outputs([("--json", json_file)], overwrite=args.overwrite, kinds={json_file: ("json",)})
    cfg = Config.make(args.quick)
    print(f"railcart bench{' --quick' if cfg.quick else ''}: {os.cpu_count()} cores, {load_average()}",
          flush=True)
    rep = measure(cfg, args.fmu_dir)
    print()
    print(header(rep))
    print()
    print(table(rep))
    if args.json:
        rep.write_json(args.json)
    return 0


if __name__ == "__main__":
    sys.exit(main())
