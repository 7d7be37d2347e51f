"""Co-simulation of the cart, in five floors, each importing only the floors below it:

  scenarios/     the scenario as data: files, --set items, the schedule, an SSP as input
  results/       a run's results: the recorded table, its file formats, its summary figures
  engine/        the engine: FMU instances, the master, its C stream, the wall-clock watch
  judge/         the judges: the monolithic reference, the error sweep, the verification
  presentation/  what a person reads: plots, the animation, the jobs behind the CLI

Each subpackage's docstring lists its modules. The Python API below (``railcart.cosim.run``,
``load`` ...) is imported on first use, so ``import railcart.cosim.scenarios.scenario`` does not
load the master, fmpy or numpy's users.
"""

import importlib

_EXPORTS = {"run": "railcart.cosim.engine.master",
            "Result": "railcart.cosim.results.result", "RunError": "railcart.cosim.results.result",
            "Scenario": "railcart.cosim.scenarios.scenario",
            "ScenarioError": "railcart.cosim.scenarios.scenario",
            "load": "railcart.cosim.scenarios.scenario", "loads": "railcart.cosim.scenarios.scenario"}

__all__ = list(_EXPORTS)


def __getattr__(name: str):
    if name in _EXPORTS:
        value = getattr(importlib.import_module(_EXPORTS[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__():
    return sorted({*globals(), *_EXPORTS})
