"""railcart plot: signals of a result file against time, one axis per unit
(railcart.cosim.presentation.plotting)."""

from __future__ import annotations

import argparse
import re
from pathlib import Path

from .common import overwrite_option

NAME = "plot"


def size(text: str) -> tuple[int, int]:
    """WIDTHxHEIGHT in pixels, e.g. 1200x800."""
    m = re.fullmatch(r"\s*(\d+)\s*[xX]\s*(\d+)\s*", text)
    if not m:
        raise argparse.ArgumentTypeError(f"{text!r}: give WIDTHxHEIGHT in pixels, e.g. 1200x800")
    w, h = int(m[1]), int(m[2])
    from railcart.cosim.presentation.plotting import MAX_SIZE, MIN_SIZE

    if not (MIN_SIZE <= w <= MAX_SIZE and MIN_SIZE <= h <= MAX_SIZE):
        raise argparse.ArgumentTypeError(f"{text!r}: each side must lie in [{MIN_SIZE}, {MAX_SIZE}] px")
    return w, h


def result_argument(p: argparse.ArgumentParser) -> None:
    p.add_argument("result", help="result file: CSV, MAT or Parquet of railcart simulate/demo, the CSV "
                                  "of fmpy simulate, or a MAT result of Dymola, OpenModelica or OMSimulator")
    p.add_argument("--format", choices=("csv", "mat", "matlab", "parquet"),
                   help="format of the result file (default: from its extension, a .mat by its content)")


def add(sub) -> None:
    s = sub.add_parser(NAME, help="plot signals of a result file against time, one axis per unit")
    result_argument(s)
    s.add_argument("signals", nargs="*", metavar="SIGNAL",
                   help="signal names or globs (v_cart, 'q[*]', 'travel.*'); none: list the file's signals")
    s.add_argument("--output", "-o", help="image file, format from its extension (default: "
                                          "<result without extension>_plot.png)")
    s.add_argument("--size", type=size, default=None, metavar="WxH",
                   help="image size in pixels (default: 1200x800)")
    s.add_argument("--title", help="title (default: the scenario's name)")
    overwrite_option(s)


def run(args) -> int:
    from railcart import files
    from railcart.cosim.presentation import plotting
    from railcart.cosim.results import formats
    from railcart.cosim.results.result import read

    result = Path(args.result)
    out = Path(args.output) if args.output else result.with_name(result.stem + "_plot.png")
    if args.signals:  # before reading: never over the result, nor over a file railcart did not write
        files.check_outputs([("image", out)], [("the result file being plotted", result)], args.overwrite,
                            {out: files.IMAGES})
    res = read(args.result, args.format)
    if not args.signals:  # names and units of another tool's file: printable, never raw bytes
        show = formats.printable
        print(f"{show(str(args.result))}: {len(res)} rows, t = {res.time[0]:g} .. {res.t_end:g} s; signals:")
        for n in res.names:
            if n != "time":
                unit = res.units.get(n, "")
                print(f"  {show(n)}" + (f" [{show(unit)}]" if unit else ""))
        if res.parameters:
            print("parameters:")
            for n, (v, unit, _) in res.parameters.items():
                print(f"  {show(n)} = {v:g}" + (f" {show(unit)}" if unit else ""))
        return 0
    title = args.title or (res.scenario_name if res.scenario_name != result.stem else result.name)
    path = plotting.signals(res, args.signals, out, args.size or plotting.DEFAULT_SIZE, title,
                            where=str(args.result))
    print(f"wrote {path}")
    return 0
