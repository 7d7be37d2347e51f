"""railcart command line: demo, verify, simulate, build, error, bench (a thin layer over
railcart.cosim.jobs and railcart.bench).

Importing this module loads no numpy, fmpy, scipy or matplotlib: each command imports
what it uses (``railcart --help`` stays fast)."""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path


def _positive(text: str) -> float:
    try:
        x = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not (math.isfinite(x) and x > 0):
        raise argparse.ArgumentTypeError(f"{text!r} must be a finite number > 0")
    return x


def _ms_list(text: str) -> tuple[float, ...]:
    try:
        steps = tuple(float(x) * 1e-3 for x in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"{text!r}: give steps in ms separated by commas, e.g. 1,2,5") from None
    if not all(math.isfinite(h) and h > 0 for h in steps):
        raise argparse.ArgumentTypeError(f"{text!r}: every step must be a finite number of ms > 0")
    return steps


class _DefaultStep:
    """master.DEFAULT_STEP (s) as help text shows it, imported only then (the master loads numpy)."""

    def __str__(self) -> str:
        from railcart.cosim.master import DEFAULT_STEP

        return f"{DEFAULT_STEP:g}"


def _step_option(p: argparse.ArgumentParser, help: str) -> None:
    """--step; ``%(default_step)s`` in help is the master's default communication step."""
    action = p.add_argument("--step", type=_positive, help=help)
    action.default_step = _DefaultStep()


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="railcart", description="Rail-guided cart with rope-suspended payload: "
                                "6-DOF model as FMI 2.0 co-simulation FMUs and their master.")
    sub = p.add_subparsers(dest="command", metavar="COMMAND")

    d = sub.add_parser("demo", help="build the FMUs if needed, run the paper's case and a full cycle, "
                                    "write CSV and Figs. 4-6 into out/")
    d.add_argument("--output", "-o", default="out", help="output folder (default: out)")
    _step_option(d, "communication step in s (default %(default_step)s)")
    d.add_argument("--stop-time", type=_positive,
                   help="end time in s for both runs (default: the scenarios')")
    d.add_argument("--fmu-dir", help="where the FMUs are (and are built): default build/ of the checkout")

    v = sub.add_parser("verify",
                       help="the paper's verification against the classical 2-DOF model (Figs. 8, 9)")
    v.add_argument("--output", "-o", default="out", help="output folder (default: out)")
    v.add_argument("--force", type=_positive, default=None, help="driving force F in N (default 5000)")
    v.add_argument("--stop-time", type=_positive, default=20.0, help="end time in s (default 20)")
    v.add_argument("--step", type=_positive, default=0.01,
                   help="communication (output) step in s (default 0.01)")
    v.add_argument("--fmu-dir", help="where the FMUs are: default build/ of the checkout")

    s = sub.add_parser("simulate", help="run a scenario file through the co-simulation master")
    s.add_argument("scenario", help="scenario file, or the name of one in examples/scenarios/")
    _step_option(s, "communication step in s (default: the scenario's, else %(default_step)s)")
    s.add_argument("--algorithm", choices=("gauss-seidel", "jacobi"), help="coupling order (default: the "
                                                                           "scenario's, else gauss-seidel)")
    s.add_argument("--stop-time", type=_positive, help="end time in s (default: the scenario's)")
    s.add_argument("--output", "-o", help="CSV file (default: out/<scenario name>.csv)")
    s.add_argument("--plot", help="also write an overview PNG to this file")
    s.add_argument("--fmu-dir", help="where the FMUs are: default build/ of the checkout")

    sub.add_parser("bench", help="benchmarks: floor, RailCart.fmu, co-simulation, baseline "
                                 "(benchmarks/RESULTS.md); railcart bench --help")

    b = sub.add_parser("build", help="build RailCart.fmu and MotorCharacteristic.fmu")
    b.add_argument("--dest", help="folder (default: build/ of the checkout)")

    e = sub.add_parser("error", help="co-simulation error against the monolithic reference over step sizes")
    e.add_argument("scenario", nargs="?", default="paper_start_lifting",
                   help="scenario file or name (default: paper_start_lifting)")
    e.add_argument("--steps", type=_ms_list, default=None, help="steps in ms, e.g. 0.5,1,2,5,10,20 (default)")
    e.add_argument("--stop-time", type=_positive, default=5.0, help="end time in s (default 5)")
    e.add_argument("--output", "-o", default="out", help="output folder (default: out)")
    e.add_argument("--fmu-dir", help="where the FMUs are: default build/ of the checkout")
    return p


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    if argv[:1] == ["bench"]:  # options of its own: railcart bench --help
        from railcart import bench

        return bench.main(argv[1:])
    args = parser().parse_args(argv)
    if args.command is None:
        parser().print_help()
        return 2
    from railcart.cosim import jobs
    from railcart.cosim.fmus import FMUCallError
    from railcart.cosim.scenario import ScenarioError
    from railcart.physics.cart import ModelError

    try:
        if args.command == "build":
            from railcart.fmi import builder

            builder.build_all(Path(args.dest) if args.dest else None)
            return 0
        if args.command == "demo":
            job = jobs.demo(args.output, fmu_dir=args.fmu_dir, step=args.step, stop_time=args.stop_time)
        elif args.command == "verify":
            kw = {"F": args.force} if args.force else {}
            job, _ = jobs.verification(args.output, stop_time=args.stop_time, step=args.step,
                                       fmu_dir=args.fmu_dir, **kw)
        elif args.command == "simulate":
            job = jobs.simulate(args.scenario, step=args.step, algorithm=args.algorithm,
                                stop_time=args.stop_time, output=args.output, plot=args.plot,
                                fmu_dir=args.fmu_dir)
        elif args.command == "error":
            from railcart.cosim.error import DEFAULT_STEPS

            job, _ = jobs.error_sweep(args.scenario, args.steps or DEFAULT_STEPS, args.stop_time, args.output,
                                      fmu_dir=args.fmu_dir)
        else:  # pragma: no cover - argparse rejects other commands
            return 2
    except (ScenarioError, FMUCallError, ModelError, ValueError, FileNotFoundError) as exc:
        print(f"railcart {args.command}: error: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print(f"railcart {args.command}: interrupted", file=sys.stderr)
        return 130
    return 0 if job.ok else 1


if __name__ == "__main__":
    sys.exit(main())
