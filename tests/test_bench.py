"""Smoke test of the benchmarks (railcart.bench) and the accuracy of the paths they compare.

Timings are printed by the benchmark, never asserted here. Asserted: the tables are printed with
finite figures, the baseline (the monolithic reference, LSODA rtol 1e-6) and the co-simulation
reproduce the tight reference (LSODA rtol 1e-9) within stated tolerances, the native hot path and
the Python path end in the same state, and RailCart.fmu from a C host ends where the C stepper
alone ends.
"""

import json
import math
import os
import re
import shutil
from pathlib import Path

import pytest

from railcart import bench
from railcart.bench import keys as K

#: max |x - x_ref| / max |x_ref| over the compared signals (K.ACCURACY_SIGNALS), first 0.5 s of the
#: paper's scenario (start transient, the hardest part). Measured: baseline 5e-5, co-simulation
#: 4e-3 at 1 ms and 6e-2 at 10 ms (the coupling torque M_coupling; the motor torque is held over
#: each communication step). The bounds leave a factor of about 3 to 20.
TOLERANCE = {K.baseline(1e-6): 1e-3, K.key(K.COSIM, 1e-3, K.HOT): 2e-2, K.key(K.COSIM, 1e-2, K.HOT): 0.2}
NUMBER = re.compile(r"-?[0-9.]+(e[-+]?\d+)?")


@pytest.mark.slow  # end to end: whole runs in other processes and hosts
def test_quick_bench_prints_the_tables_and_agrees_with_the_reference(fmu_dir, tmp_path, capsys):
    out = tmp_path / "bench.json"
    assert bench.main(["--quick", "--fmu-dir", str(fmu_dir), "--json", str(out)]) == 0
    text = capsys.readouterr().out
    data = json.loads(out.read_text())

    # the tables, with finite figures in every row of the measurements (load column included)
    for heading in ("| measurement | steps | wall s |", "Targets (issue 5):", "Targets (issue 9):",
                    "Targets (issue 16, the standalone FMUs",
                    "The native hot path against the Python path", "Load (os.getloadavg)"):
        assert heading in text, heading
    main = text[text.index("| measurement | steps | wall s |"):text.index("Ratios (same run")]
    kinds = ("| floor", "| RailCart.fmu alone", "| C stepper", "| co-simulation (", "| FMI calls alone",
             "| standalone RailCart.fmu")
    measured = [r for r in main.splitlines() if r.startswith(kinds)]
    # RailCart.fmu from C, stepper from C; the standalone RailCart.fmu from C beside the stepper
    c_hosts = 4 + 4 if shutil.which("gcc") or shutil.which("cc") else 0
    assert len(measured) == 2 + 4 + 2 + 2 + 2 + c_hosts, measured
    for row in measured:
        cells = [c.strip() for c in row.strip("|").split("|")][1:]
        numbers = [float(c) for c in cells if NUMBER.fullmatch(c)]
        assert len(numbers) == 8 and all(math.isfinite(x) and x >= 0 for x in numbers), row
    for key, row in data["rows"].items():
        assert math.isfinite(row["wall"]) and row["wall"] > 0, key
        assert row["load"].startswith("load average"), key
    assert len(data["targets"]["issue 5"]) == 7 and len(data["targets"]["issue 9"]) == 6
    for m in data["memory"].values():
        assert m["peak_kb"] > 0 and m["rows"] > 0
    study = data["study"]  # --quick: 4 runs of 1 s on 1 and 2 workers, the same study on each
    assert study["runs"] == 4 and set(study["walls"]) == {"1", "2"}
    assert all(math.isfinite(w) and w > 0 for w in study["walls"].values())

    # accuracy (not timing): each path against the tight reference
    errors = data["errors"]
    for name, tol in TOLERANCE.items():
        err = errors[name]
        assert all(math.isfinite(v) for v in err.values()), (name, err)
        assert err["max"] <= tol, f"{name}: max relative error {err['max']:.2e} > {tol:g}: {err}"
    # and the finer step is the more accurate
    assert errors[K.key(K.COSIM, 1e-3, K.HOT)]["max"] < errors[K.key(K.COSIM, 1e-2, K.HOT)]["max"]

    # the native hot path gives the numbers of the Python path, to the bit
    finals = data["finals"]
    for kind in (K.FMU_CTYPES, K.COSIM):
        for h in K.STEPS:
            hot, py = finals[K.key(kind, h, K.HOT, "paths")], finals[K.key(kind, h, K.PYTHON, "paths")]
            assert hot == py and all(math.isfinite(x) for x in hot), (kind, h, hot, py)
    if c_hosts:  # the FMU's hot path from C is the C stepper's computation
        assert data["identical"] == {**{K.key(K.FMU_C, h, K.HOT): True for h in K.STEPS},
                                     **{K.key(K.FMU_C, h, None, "standalone"): True for h in K.STEPS}}
        sa = data["standalone"]["standalone"]  # issue 16: set-up, memory, a fresh short run
        assert sa["init_us"] > 0 and sa["kb_per_instance"] > 0 and sa["fresh_s"] > 0, sa


def test_held_inputs_zero_order_hold():
    cols = {"time": [0.0, 0.01, 0.02], "M1": [1.0, 2.0, 3.0], "M2": [0.0] * 3, "M1st": [0.0] * 3,
            "M2st": [5.0, 5.0, 6.0]}
    rows = bench.held_inputs(cols, 0.005, 7)
    assert [r[0] for r in rows] == [1.0, 1.0, 2.0, 2.0, 3.0, 3.0, 3.0]  # last row held beyond the end
    assert rows[-1][3] == 6.0


def test_errors_on_the_grid_only():
    ref = {"time": [0.0, 0.01, 0.02], **{s: [1.0, 2.0, 4.0] for s in K.ACCURACY_SIGNALS}}
    run = {"time": [0.0, 0.005, 0.01, 0.015, 0.02],
           **{s: [1.0, 99.0, 2.0, 99.0, 3.0] for s in K.ACCURACY_SIGNALS}}
    err = bench.errors(run, ref)
    assert err["max"] == pytest.approx(0.25)  # |3 - 4| / 4; the off-grid rows are ignored


def test_keys_are_made_in_one_place():
    assert K.key(K.COSIM, 1e-3, K.HOT) == "co-simulation 1ms hot"
    assert K.key(K.LIBCOSIM, 1e-2, K.PYTHON, "paths") == "libcosim 10ms python paths"
    assert K.baseline(1e-6) == "baseline rtol 1e-06" and K.key(K.FLOOR) == "floor"


@pytest.mark.slow
def test_the_benchs_plain_pythonfmu_fmu_exits_without_touching_freed_memory(tmp_path):
    """Issue 20, item 8: one full `railcart bench` in twelve ended in `corrupted double-linked list`
    at exit. The cause: the bench's Floor.fmu (pythonfmu's plain binary) frees its static PyState
    in the exit handlers and then writes into it from its library destructor. Under valgrind that
    write is an invalid access in finalizePythonInterpreter, every time; the bench's RawSlave now
    calls finalizePythonInterpreter from atexit first."""
    import subprocess
    import sys

    if shutil.which("valgrind") is None:
        pytest.fail("valgrind is needed: apt-get install -y valgrind")
    script = Path(__file__).parent / "native" / "floor_exit.py"
    env = {**os.environ, "PYTHONMALLOC": "malloc"}
    res = subprocess.run(["valgrind", sys.executable, str(script), str(tmp_path)], capture_output=True,
                         text=True, env=env, timeout=900)
    assert res.returncode == 0 and "FLOOR_DONE" in res.stdout, res.stderr[-3000:]
    assert "ERROR SUMMARY" in res.stderr  # valgrind ran
    # valgrind names a function only in the stack of an error it reports
    at = res.stderr.find("finalizePythonInterpreter")
    assert at < 0, "an exit that touches freed memory:\n" + res.stderr[max(0, at - 1500):at + 1500]


@pytest.mark.slow
def test_the_benchs_in_process_hosts_exit_cleanly_many_times(fmu_dir, tmp_path):
    """Issue 20, item 8: fmpy (the plain Floor.fmu and RailCart.fmu), ctypes, libcosim and a Dask
    worker in one process, then exit; 16 times with glibc's heap checks (MALLOC_CHECK_=3 aborts on
    a corrupted heap, MALLOC_PERTURB_ fills freed blocks): every exit code 0. (The failure was one
    exit in twelve; the valgrind test above sees its cause every time.)"""
    import subprocess
    import sys

    script = Path(__file__).parent / "native" / "bench_hosts_exit.py"
    work = tmp_path / "work"
    work.mkdir()
    env = {**os.environ, "MALLOC_CHECK_": "3", "MALLOC_PERTURB_": "165"}
    for k in range(16):
        res = subprocess.run([sys.executable, str(script), str(fmu_dir), str(work)], capture_output=True,
                             text=True, env=env, timeout=600)
        assert res.returncode == 0 and "HOSTS_DONE" in res.stdout, (k, res.returncode, res.stderr[-3000:])
