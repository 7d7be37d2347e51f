"""The keys of a benchmark report (its rows and errors): made here and nowhere else.

A key names what was measured, the communication step and, where both are measured, the FMUs'
path (``HOT``: the native hot path; ``PYTHON``: every call in Python, RAILCART_HOT_PATH=0).
"""

from __future__ import annotations

HOT, PYTHON = "hot", "python"
PATHS = (HOT, PYTHON)
STEPS = (1e-3, 1e-2)  # s: the communication steps measured

FLOOR = "floor"  # a trivial pythonfmu FMU through fmpy: set 1 input, doStep, get 2 outputs
FLOOR_DOSTEP = "floor doStep"
FMU_FMPY = "RailCart fmpy"  # RailCart.fmu alone through fmpy's FMU2Slave
FMU_CTYPES = "RailCart ctypes"  # ... through raw ctypes calls from Python
FMU_C = "RailCart C host"  # ... from a C program
STEPPER_CTYPES = "C stepper ctypes"  # the compiled stepper alone, one ctypes call per step
STEPPER_C = "C stepper C"  # ... from a C program
COSIM = "co-simulation"  # the paper's case through railcart.cosim.run (cart + 2 motor FMUs)
FMI_CALLS = "FMI calls alone"  # the same three FMUs: a step's FMI calls in a bare loop
LIBCOSIM = "libcosim"  # the same system in libcosim; setting: see hosts.LIBCOSIM_SETTINGS
BASELINE = "baseline"  # the monolithic reference at a tolerance, timed
REFERENCE = "reference"  # the tight monolithic reference the errors are taken against
STUDY = "study"  # a 64-run parameter study of 10 s runs on 1 and 2 Dask workers (--quick: 4 of 1 s)
#: the signals (cart outputs) an error is taken on: the keys of an error besides "max"
ACCURACY_SIGNALS = ("q[4]", "v_cart", "dq[1]", "q[6]", "rope_length", "M_coupling")
#: the stream comparison (key setting "streams"): (step s, output interval s or None) measured
STREAM_CASES = ((1e-3, None), (1e-3, 1e-2), (1e-2, None))
STREAMS = ("python", "c")  # railcart.cosim.engine.master.STREAMS
BARE_C = "bare C host"  # the setting of the FMI calls alone in a C loop (railcart.cosim.engine.cstream)


def key(kind: str, h: float | None = None, path: str | None = None, setting: str | None = None) -> str:
    """The key of a measurement: kind, step (ms), path, setting, e.g. 'co-simulation 1ms hot'."""
    parts = [kind]
    if h is not None:
        parts.append(f"{h * 1e3:g}ms")
    if path is not None:
        parts.append(path)
    if setting is not None:
        parts.append(setting)
    return " ".join(parts)


def baseline(rtol: float) -> str:
    """The key of the baseline at rtol."""
    return f"{BASELINE} rtol {rtol:g}"


def stream_key(stream: str, h: float, interval: float | None) -> str:
    """The key of a co-simulation run on a stream, e.g. 'co-simulation 1ms hot c every 10ms streams'."""
    what = "every step" if not interval else f"every {interval * 1e3:g}ms"
    return key(COSIM, h, HOT, f"{stream} {what} streams")


def bare_c_key(h: float) -> str:
    """The key of the FMI calls alone in a C loop at step h (s)."""
    return key(FMI_CALLS, h, HOT, f"{BARE_C} streams")
