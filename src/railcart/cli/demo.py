"""railcart demo: the paper's case and a full cycle, CSV and Figs. 4-6
(railcart.cosim.presentation.jobs.demo)."""

from .common import CommandFailed, fmu_dir_option, overwrite_option, positive, step_option

NAME = "demo"


def add(sub) -> None:
    d = sub.add_parser(NAME, help="build the FMUs if needed, run the paper's case and a full cycle, "
                                  "write CSV and Figs. 4-6 into out/")
    d.add_argument("--output", "-o", default="out", help="output folder (default: out)")
    step_option(d, "communication step in s (default %(default_step)s)")
    d.add_argument("--stop-time", type=positive, help="end time in s for both runs (default: the scenarios')")
    overwrite_option(d)
    fmu_dir_option(d)


def run(args) -> int:
    from railcart.cosim.presentation import jobs

    job = jobs.demo(args.output, fmu_dir=args.fmu_dir, step=args.step, stop_time=args.stop_time,
                    overwrite=args.overwrite)
    if not job.ok:
        raise CommandFailed("; ".join(job.errors) or "a run failed")
    return 0
