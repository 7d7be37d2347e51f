"""railcart: the rail-guided cart with a rope-suspended payload as FMI 2.0 co-simulation FMUs.

Packages and modules, lowest floor first (docs/architecture.md):

    physics   the Lagrangian model, its C core and native loading; knows nothing of FMI
    system, paths, files, quantity
              the cart system in one place; where things are; how files are written; units
    runtime   what ships inside every FMU
    fmi       building and export: the FMUs, the standalone builds, the SSP; docgen: the
              docs' tables printed from the code
    cosim     co-simulation: scenarios, results, the engine, the judges, presentation
    study     parameter studies and design optimization on Dask
    bench     the benchmarks
    cli       the command line

``railcart.sweep(study, ...)`` runs a parameter study (``railcart.study.sweep.sweep``) and returns
its table as a pandas DataFrame; ``railcart.optimize(optimization, ...)`` a design optimization
(``railcart.study.optimize.optimize``) and returns its Pareto set. Both are imported on first use
(``import railcart`` stays light).
"""


def __getattr__(name: str):
    if name == "sweep":
        from railcart.study.sweep import sweep

        return sweep
    if name == "optimize":
        from railcart.study.optimize import optimize

        return optimize
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
