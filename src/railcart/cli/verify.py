"""railcart verify: the paper's verification against the classical 2-DOF model (Figs. 8, 9)."""

from .common import CommandFailed, fmu_dir_option, overwrite_option, positive

NAME = "verify"


def add(sub) -> None:
    v = sub.add_parser(NAME, help="the paper's verification against the classical 2-DOF model (Figs. 8, 9)")
    v.add_argument("--output", "-o", default="out", help="output folder (default: out)")
    v.add_argument("--force", type=positive, default=None, help="driving force F in N (default 5000)")
    v.add_argument("--stop-time", type=positive, default=20.0, help="end time in s (default 20)")
    v.add_argument("--step", type=positive, default=0.01,
                   help="communication (output) step in s (default 0.01)")
    overwrite_option(v)
    fmu_dir_option(v, built=False)


def run(args) -> int:
    from railcart.cosim.presentation import jobs

    kw = {"F": args.force} if args.force else {}
    job, _ = jobs.verification(args.output, stop_time=args.stop_time, step=args.step,
                               fmu_dir=args.fmu_dir, overwrite=args.overwrite, **kw)
    if not job.ok:
        raise CommandFailed("; ".join(job.errors) or "a run failed")
    return 0
