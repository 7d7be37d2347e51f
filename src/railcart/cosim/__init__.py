"""Co-simulation of the cart: scenarios as data, the fmpy master, its error against a monolithic run.

Modules, each importing only those above it:
  scenario   TOML scenario files -> Scenario (ScenarioError names file, key, value)
  settings   --set items (names as users know them) applied to a Scenario, checked as a file is
  schedule   entries that fire at a time or on a condition; settings they switch
  fmus       fmpy FMU2Slave instances with the FMU log captured; build when needed
  result     the recorded table (numpy structured array), to pandas
  formats    result files: CSV with units, MAT, Parquet, fmpy's CSV (read and write)
  stability  stability limit of the explicit motor coupling (communication step)
  master     the master: Gauss-Seidel / Jacobi, fixed step, recording, failures
  reference  the same scenario in one integration (railcart.physics.run.Continuous): the judge
  error      co-simulation error: master against reference, sweep over the step
  verify     the paper's verification against the classical 2-DOF model (Eq. 13)
  report     summary figures of a run (peak coupling torque, swing, speeds)
  plots      the figures of the demo and the verification (matplotlib)
  plotting   any signals of a result against time, one axis per unit (railcart plot)
  animation  the motion to scale: rail, cart, rope, payload (railcart animate)
  jobs       demo, simulate, verify and error sweep as the CLI runs them

The names below are imported on first use (``import railcart.cosim.scenario`` does not
load the master, fmpy or numpy's users).
"""

import importlib

_EXPORTS = {"run": "master", "Result": "result", "RunError": "result",
            "Scenario": "scenario", "ScenarioError": "scenario", "load": "scenario", "loads": "scenario"}

__all__ = list(_EXPORTS)


def __getattr__(name: str):
    if name in _EXPORTS:
        value = getattr(importlib.import_module(f".{_EXPORTS[name]}", __name__), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__():
    return sorted({*globals(), *_EXPORTS})
