"""railcart: the rail-guided cart with a rope-suspended payload as FMI 2.0 co-simulation FMUs.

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
