"""Benchmarks (issues 5 and 9): what one doStep and one co-simulation cost, against the floor,
the compiled stepper alone, libcosim and the monolithic baseline.

``railcart bench`` / ``python benchmarks/bench.py`` (``--quick``: the smoke test). Modules:

    harness   what the measurements stand on: the FMUs, fmpy and ctypes harnesses, the recorded
              inputs, timing rows (Measurement), load, memory probes
    step      one FMU's step: the floor, RailCart.fmu through fmpy and ctypes, the C stepper
    calls     a step's FMI calls alone, from Python and in C (the bare C host)
    hosts     measurements in other processes: RailCart.fmu from a C host against the stepper
              from C (benchmarks/native/*.c), the cart system in libcosim under its settings
    study     a study's speed-up over 1 and 2 Dask workers beside the machine's ceiling
    measure   the other measurements and one run of them all (measure), the children's entry
    report    ratios, targets with met/missed, the Markdown tables (reads a Report)
    keys      the keys of the report's rows and errors, stream cases, compared signals
    cli       the command line

The benchmarks measure; they own no solver: the monolithic baseline and the judge of every
error is ``railcart.cosim.judge.reference``. Results of full runs: benchmarks/RESULTS.md.
"""

from .cli import main
from .harness import Measurement, RawSlave, floor_script, held_inputs, prepare_fmus, recorded_inputs
from .measure import GRID, Config, errors, measure
from .report import Report, table
from .step import bench_c_stepper

__all__ = ["GRID", "Config", "Measurement", "RawSlave", "Report", "bench_c_stepper",
           "errors", "floor_script", "held_inputs", "main", "measure", "prepare_fmus", "recorded_inputs",
           "table"]
