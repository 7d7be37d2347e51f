"""railcart sweep: a parameter study on Dask (railcart.study.sweep.sweep)."""

from .common import fmu_dir_option, overwrite_option, study_run_options

NAME = "sweep"


def _workers(text: str) -> int:
    import argparse

    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a whole number") from None
    if n < 1:
        raise argparse.ArgumentTypeError(f"{text!r} must be at least 1")
    return n


def add(sub) -> None:
    s = sub.add_parser(NAME, help="run a parameter study (grid, cases, Monte Carlo, Sobol) on Dask",
                       description="Run a study file: every run through the FMUs and the master, on a "
                       "Dask LocalCluster (one worker process per core) or the cluster at --scheduler. "
                       "Results go to <output>/runs.parquet as they arrive; the same command resumes an "
                       "interrupted study.")
    s.add_argument("study", help="study file, or the name of one in examples/studies/")
    s.add_argument("--scheduler", metavar="ADDRESS",
                   help="a running Dask scheduler, e.g. tcp://10.0.0.5:8786 (default: a LocalCluster)")
    s.add_argument("--workers", type=_workers,
                   help="worker processes of the LocalCluster (default: one per core)")
    s.add_argument("--output", "-o", help="the study's folder (default: out/studies/<study name>)")
    s.add_argument("--fresh", action="store_true",
                   help="discard the results recorded in the folder and start over")
    s.add_argument("--no-plots", action="store_true", help="write no PNG plots")
    overwrite_option(s)
    fmu_dir_option(s, built=True)
    study_run_options(s, "run")


def run(args) -> int:
    from railcart.study.sweep import sweep

    if args.scheduler and args.workers:
        raise ValueError("--workers sets the size of the LocalCluster; the --scheduler's cluster has its own")
    df = sweep(args.study, output=args.output, scheduler=args.scheduler, workers=args.workers,
               fresh=args.fresh, fmu_dir=args.fmu_dir, plots=not args.no_plots,
               overwrite=args.overwrite, timeout=args.timeout, progress=args.progress)
    return 0 if len(df) and df.attrs.get("summary", {}).get("complete") else 1
