"""Smoke test of the benchmarks (railcart.bench) and the accuracy of the paths they compare.

Timings are printed by the benchmark, never asserted here. Asserted: the table is printed
with finite figures, and the baseline (solve_ivp LSODA rtol 1e-6 on Cart.rhs) and the
co-simulation reproduce the tight reference (LSODA rtol 1e-9) within stated tolerances.
"""

import json
import math
import re

import pytest

from railcart import bench

pytestmark = pytest.mark.slow  # end to end: whole runs in other processes and hosts

#: max |x - x_ref| / max |x_ref| over the compared signals (bench.SIGNALS), first 0.5 s of the
#: paper's scenario (start transient, the hardest part). Measured: baseline 5e-5, co-simulation
#: 4e-3 at 1 ms and 6e-2 at 10 ms (the coupling torque M_coupling; the motor torque is held over
#: each communication step). The bounds leave a factor of about 3 to 20.
TOLERANCE = {"baseline LSODA rtol 1e-06": 1e-3, "co-simulation 1 ms": 2e-2, "co-simulation 10 ms": 0.2}


def test_quick_bench_prints_the_table_and_agrees_with_the_reference(fmu_dir, tmp_path, capsys):
    out = tmp_path / "bench.json"
    assert bench.main(["--quick", "--fmu-dir", str(fmu_dir), "--json", str(out)]) == 0
    text = capsys.readouterr().out

    # the table, with finite figures in every row
    assert "| measurement | steps | wall s |" in text
    assert "Targets (issue 5):" in text
    rows = [line for line in text.splitlines() if line.startswith("| ") and " | " in line]
    kinds = ("| floor", "| RailCart.fmu alone", "| C stepper", "| co-simulation (")
    measured = [r for r in rows if r.startswith(kinds)]
    assert len(measured) == 8, measured
    for row in measured:
        cells = [c.strip() for c in row.strip("|").split("|")][1:]
        numbers = [float(c) for c in cells if re.fullmatch(r"-?[0-9.]+(e[-+]?\d+)?", c)]
        assert len(numbers) == 7 and all(math.isfinite(x) and x >= 0 for x in numbers), row

    data = json.loads(out.read_text())
    for key, row in data["rows"].items():
        assert math.isfinite(row["wall"]) and row["wall"] > 0, key
    assert len(data["targets"]) == 7
    for m in data["memory"].values():
        assert m["peak_kb"] > 0 and m["rows"] > 0

    # accuracy (not timing): each path against the tight reference
    errors = data["errors"]
    for name, tol in TOLERANCE.items():
        err = errors[name]
        assert all(math.isfinite(v) for v in err.values()), (name, err)
        assert err["max"] <= tol, f"{name}: max relative error {err['max']:.2e} > {tol:g}: {err}"
    # and the finer step is the more accurate
    assert errors["co-simulation 1 ms"]["max"] < errors["co-simulation 10 ms"]["max"]


def test_held_inputs_zero_order_hold():
    cols = {"time": [0.0, 0.01, 0.02], "M1": [1.0, 2.0, 3.0], "M2": [0.0] * 3, "M1st": [0.0] * 3,
            "M2st": [5.0, 5.0, 6.0]}
    rows = bench.held_inputs(cols, 0.005, 7)
    assert [r[0] for r in rows] == [1.0, 1.0, 2.0, 2.0, 3.0, 3.0, 3.0]  # last row held beyond the end
    assert rows[-1][3] == 6.0


def test_errors_on_the_grid_only():
    ref = {"time": [0.0, 0.01, 0.02], **{s: [1.0, 2.0, 4.0] for s in bench.SIGNALS}}
    run = {"time": [0.0, 0.005, 0.01, 0.015, 0.02], **{s: [1.0, 99.0, 2.0, 99.0, 3.0] for s in bench.SIGNALS}}
    err = bench.errors(run, ref)
    assert err["max"] == pytest.approx(0.25)  # |3 - 4| / 4; the off-grid rows are ignored
