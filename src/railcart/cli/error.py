"""railcart error: the co-simulation error against the monolithic reference over step sizes."""

from .common import fmu_dir_option, ms_list, overwrite_option, positive

NAME = "error"
#: what `railcart error --help` says of the command
ABOUT = ("The co-simulation error of each signal against the monolithic reference, in % of the signal's "
         "range, for both coupling orders and each step; a run is 'ok' only within the documented "
         "tolerance (else the table says what exceeds it).")


def add(sub) -> None:
    e = sub.add_parser(NAME, description=ABOUT,
                       help="co-simulation error against the monolithic reference over step sizes")
    e.add_argument("scenario", nargs="?", default="paper_start_lifting",
                   help="scenario file or name (default: paper_start_lifting)")
    e.add_argument("--steps", type=ms_list, default=None, help="steps in ms, e.g. 0.5,1,2,5,10,20 (default)")
    e.add_argument("--stop-time", type=positive, default=5.0, help="end time in s (default 5)")
    e.add_argument("--output", "-o", default="out", help="output folder (default: out)")
    overwrite_option(e)
    fmu_dir_option(e, built=False)


def run(args) -> int:
    from railcart.cosim.judge.error import DEFAULT_STEPS
    from railcart.cosim.presentation import jobs

    job, _ = jobs.error_sweep(args.scenario, args.steps or DEFAULT_STEPS, args.stop_time, args.output,
                              fmu_dir=args.fmu_dir, overwrite=args.overwrite)
    return 0 if job.ok else 1
