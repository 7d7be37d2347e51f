"""railcart sweep: a parameter study on Dask (railcart.study.sweep.sweep)."""

from .common import count, fmu_dir_option, integer_type, overwrite_option, study_run_options

NAME = "sweep"


_run_number = integer_type(0, " is not a run number (0, 1, ...)", ": run numbers start at 0")


def add(sub) -> None:
    s = sub.add_parser(NAME, help="run a parameter study (grid, cases, Monte Carlo, Sobol) on Dask",
                       description="Run a study file: every run through the FMUs and the master, on a "
                       "Dask LocalCluster (one worker process per core) or the cluster at --scheduler. "
                       "Results go to <output>/runs.parquet as they arrive; the same command resumes an "
                       "interrupted study.")
    s.add_argument("study", help="study file, or the name of one in examples/studies/")
    s.add_argument("--scheduler", metavar="ADDRESS",
                   help="a running Dask scheduler, e.g. tcp://10.0.0.5:8786 (default: a LocalCluster)")
    s.add_argument("--workers", type=count,
                   help="worker processes of the LocalCluster (default: one per core)")
    s.add_argument("--output", "-o", help="the study's folder (default: out/studies/<study name>)")
    s.add_argument("--fresh", action="store_true",
                   help="discard the results recorded in the folder and start over")
    s.add_argument("--no-plots", action="store_true", help="write no PNG plots")
    s.add_argument("--run", type=_run_number, metavar="N",
                   help="rerun run N of the study alone, here, recording every signal, written as railcart "
                        "simulate writes (--result, default out/<study>-<N>.csv); its figures are compared "
                        "with the row of the study's runs.parquet when it has one")
    s.add_argument("--result", metavar="FILE", help="with --run: the result file (.csv, .mat, .parquet)")
    s.add_argument("--base", metavar="PATH",
                   help="the base scenario instead of the study file's scenario key: a scenario file, an "
                        "SSP (build/RailCartSystem.ssp: its system, parameter sets and DefaultExperiment, "
                        "run on its own FMUs) or an .ssv parameter set on the build's RailCartSystem.ssp")
    overwrite_option(s)
    fmu_dir_option(s, built=True)
    study_run_options(s, "run")


def run(args) -> int:
    from railcart.study.sweep import load_study, study_folder, sweep

    study = args.study
    if args.base:
        from railcart.study import spec

        study = spec.with_base(args.study, args.base)
    if args.result and args.run is None:
        raise ValueError("--result is the result file of --run N")
    if args.run is not None:
        from railcart.study import rerun

        st = load_study(study)
        job = rerun.rerun(st, args.run, folder=study_folder(st, args.output), output=args.result,
                          fmu_dir=args.fmu_dir, overwrite=args.overwrite)
        return 0 if job.ok else 1
    if args.scheduler and args.workers:
        raise ValueError("--workers sets the size of the LocalCluster; the --scheduler's cluster has its own")
    df = sweep(study, output=args.output, scheduler=args.scheduler, workers=args.workers,
               fresh=args.fresh, fmu_dir=args.fmu_dir, plots=not args.no_plots,
               overwrite=args.overwrite, timeout=args.timeout, progress=args.progress)
    return 0 if len(df) and df.attrs.get("summary", {}).get("complete") else 1
