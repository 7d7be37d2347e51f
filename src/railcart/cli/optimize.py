"""railcart optimize: a multi-objective design optimization on Dask (railcart.study.optimize.optimize)."""

from .common import count, fmu_dir_option, overwrite_option, study_run_options

NAME = "optimize"


def add(sub) -> None:
    s = sub.add_parser(NAME, help="multi-objective design optimization (NSGA-II) on Dask",
                       description="Run an optimization file (examples/optimizations/): NSGA-II over the "
                       "variables, against the objectives, subject to the constraints, every candidate "
                       "run on a Dask LocalCluster (one worker process per core) or the cluster at "
                       "--scheduler, each evaluation recorded in <output>/evaluations.parquet as it "
                       "arrives; the same command resumes. Writes pareto.csv, pareto.parquet and "
                       "pareto.png and prints the `railcart simulate` line of each Pareto point.")
    s.add_argument("optimization", help="optimization file, or the name of one in examples/optimizations/")
    s.add_argument("--budget", type=count, metavar="N",
                   help="evaluations in all, those recorded included (default: the file's optimizer.budget)")
    s.add_argument("--scheduler", metavar="ADDRESS",
                   help="a running Dask scheduler, e.g. tcp://10.0.0.5:8786 (default: a LocalCluster)")
    s.add_argument("--workers", type=count,
                   help="worker processes of the LocalCluster (default: one per core)")
    s.add_argument("--output", "-o", help="the optimization's folder (default: out/optimizations/<name>)")
    s.add_argument("--fresh", action="store_true", help="discard the evaluations recorded and start over")
    s.add_argument("--no-plots", action="store_true", help="write no PNG plot of the front")
    overwrite_option(s)
    fmu_dir_option(s, built=True)
    study_run_options(s, "evaluation")


def run(args) -> int:
    from railcart.study.optimize import optimize

    if args.scheduler and args.workers:
        raise ValueError("--workers sets the size of the LocalCluster; the --scheduler's cluster has its own")
    front = optimize(args.optimization, output=args.output, budget=args.budget, scheduler=args.scheduler,
                     workers=args.workers, fresh=args.fresh, fmu_dir=args.fmu_dir, plots=not args.no_plots,
                     overwrite=args.overwrite, timeout=args.timeout, progress=args.progress)
    return 0 if len(front) else 1
