"""Parameter studies: many runs of a scenario with varied parameters, on Dask (``railcart sweep``).

``spec`` reads a study file into its runs; ``worker`` runs one on a Dask worker (the FMUs sent
along, the instances kept and reset between runs); ``store`` keeps the results in Parquet as they
arrive (and resumes); ``sweep`` drives a study (``railcart.sweep``); ``analysis`` and ``plots``
make its summary and figures; ``bench`` measures the speed-up over workers; ``optimize`` is the
design optimization (``railcart.optimize``) on the same workers and store. Importing this
package loads nothing heavy: pandas, dask and SALib come with the module that needs them.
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
