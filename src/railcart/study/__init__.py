"""Parameter studies: many runs of a scenario with varied parameters, on Dask (``railcart sweep``).

    spec          study files as data: a Study and its runs; the FMUs of its runs
    optimization  optimization files as data (railcart optimize)
    batches       how the runs go to the workers: guided batch sizes
    worker        what runs on a Dask worker: the FMUs sent along, kept instances, one run or a batch
    store         the results in Parquet as they arrive (and resumes)
    rerun         one run alone: its railcart simulate line, railcart sweep STUDY --run N, units
    sweep         drives a study (railcart.sweep), starts its LocalCluster
    analysis      the summary: ranges, effects, quantiles, Sobol indices
    plots         the study's figures
    optimize      design optimization with pymoo's NSGA-II (railcart.optimize) on the same workers

Importing this package loads nothing heavy: pandas, dask and SALib come with the module that needs them.
"""

from __future__ import annotations

__all__ = ["sweep", "optimize", "load", "StudyError"]


def __getattr__(name: str):
    if name == "sweep":
        from .sweep import sweep

        return sweep
    if name == "optimize":
        from .optimize import optimize

        return optimize
    if name in ("load", "StudyError"):
        from . import spec

        return getattr(spec, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
