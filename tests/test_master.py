"""The co-simulation master: against the monolithic reference, its connections, failures, files."""

from __future__ import annotations

import math

import numpy as np
import pytest

from railcart.cosim import RunError, load, loads, run
from railcart.cosim.engine.master import check_step
from railcart.cosim.judge.error import TOLERANCE, compare, within_tolerance
from railcart.cosim.judge.reference import reference
from railcart.cosim.results.result import read_csv
from railcart.physics.motor import N_SMOOTH
from railcart.physics.parameters import DEFAULTS
from railcart.system import DEFAULT_STEP, step_of

T = 1.5  # s: the start transient (peak coupling torque at 0.05 s) and the first swing (max at 1.4 s)
REF_STEP = 0.005  # s: the reference is recorded (and compared) every 5 ms
T_START = 0.3  # s: ... and over the start transient every 1 ms


@pytest.fixture(scope="module")
def paper():
    return load("paper_start_lifting")


@pytest.fixture(scope="module")
def ref(paper):
    """The monolithic run: motor characteristics inside one Radau integration (no condition
    entry fires before T, so there is nothing to replay)."""
    return reference(paper, REF_STEP, stop_time=T)


@pytest.fixture(scope="module")
def runs(paper, fmu_dir):
    out = {}
    for alg, steps in (("gauss-seidel", (1e-3, 2e-3, 5e-3)), ("jacobi", (1e-3, 5e-3))):
        for h in steps:
            res = run(paper, step=h, algorithm=alg, stop_time=T, fmu_dir=fmu_dir, progress=False)
            assert res.ok, res.message
            out[alg, h] = res
    return out


def test_reference_is_the_paper_case(paper, ref):
    """The reference itself: the motor torque follows the linear law at the shaft speed it
    integrates, and the coupling peaks at about 2.5 W r (the paper's Fig. 4)."""
    d = paper.travel.physics()
    c = d.characteristic
    n = d.i * ref["dq[1]"] * 30 / math.pi
    M = c.M_start * (1 - n / c.n_0)
    expected = np.where(M * n >= 0, d.i * d.eta * M, d.i * M / d.eta)
    outside = np.abs(n) >= N_SMOOTH  # (inside, the efficiency switch is smoothed: test_motor.py)
    assert outside.mean() > 0.95
    assert np.allclose(ref["M1"][outside], expected[outside], rtol=1e-9, atol=1e-6)
    assert np.allclose(ref["M1"], d.evaluate(ref["dq[1]"], 1).M, rtol=1e-9, atol=1e-6)
    ratio = ref["M_coupling"].max() / (DEFAULTS["W"] * DEFAULTS["r"])
    assert 2.0 < ratio < 3.0


@pytest.fixture(scope="module")
def ref_start(paper):
    """The start transient, where the coupling torque peaks, at every communication point."""
    return reference(paper, DEFAULT_STEP, stop_time=T_START)


@pytest.mark.parametrize("algorithm", ["gauss-seidel", "jacobi"])
def test_master_agrees_with_monolithic_reference_at_default_step(runs, ref, ref_start, algorithm):
    res = runs[algorithm, DEFAULT_STEP]
    errors = compare(res, ref)
    assert set(errors) == set(TOLERANCE)
    assert not within_tolerance(errors), errors
    # the coupling torque over the start transient, where it peaks, on the 1 ms grid (a 5 ms
    # grid misses part of its error; its range is that of the whole run)
    errors = compare(res.until(T_START), ref_start, signals=("M_coupling",))
    assert np.ptp(ref_start["M_coupling"]) == pytest.approx(np.ptp(ref["M_coupling"]), rel=0.01)
    assert not within_tolerance(errors), errors
    # and not by accident of a flat signal: the signals move
    assert np.ptp(ref_start["M_coupling"]) > 1000 and np.ptp(ref["swing_deg"]) > 0.5


def test_coupling_error_shrinks_with_the_step(runs, ref):
    e = {key: compare(res, ref) for key, res in runs.items()}
    gs = [e["gauss-seidel", h] for h in (1e-3, 2e-3, 5e-3)]
    for name in ("M_coupling", "v_cart", "swing_deg", "rope_length"):
        assert gs[0][name] < gs[1][name], name
        assert e["jacobi", 1e-3][name] < e["jacobi", 5e-3][name], name
    for name in ("M_coupling", "v_cart", "rope_length"):
        a, c = gs[0][name], gs[2][name]
        assert c > 2.5 * a, (name, a, c)  # first order: 5 times the step, about 5 times the error
    # (the swing angle's error at 5 ms peaks earlier, at 0.3 s, with about the 2 ms value)
    # Jacobi feeds the cart the torque of one step earlier: larger error at the same step
    for name in ("M_coupling", "v_cart", "swing_deg"):
        assert e["jacobi", 1e-3][name] > e["gauss-seidel", 1e-3][name]


def test_connections_gauss_seidel_and_jacobi(runs, paper):
    """Every row: the motors get the cart's shaft speeds; Gauss-Seidel hands the torque of this
    speed to the cart, Jacobi the torque of the speed one step earlier."""
    tr, ho = paper.travel.physics(), paper.hoist.physics()
    gs = runs["gauss-seidel", 1e-3]
    assert np.array_equal(gs["travel.w"], gs["dq[1]"]) and np.array_equal(gs["hoist.w"], gs["dq[5]"])
    assert np.allclose(gs["M1"], tr.evaluate(gs["dq[1]"], 1).M, rtol=1e-12)
    assert np.allclose(gs["M2"], ho.evaluate(gs["dq[5]"], 1).M, rtol=1e-12)
    assert np.array_equal(gs["M1"], gs["travel.M"])
    jc = runs["jacobi", 1e-3]
    assert np.array_equal(jc["travel.w"], jc["dq[1]"])
    assert np.allclose(jc["M1"][1:], tr.evaluate(jc["dq[1]"][:-1], 1).M, rtol=1e-12)
    assert not np.allclose(jc["M1"][1:], tr.evaluate(jc["dq[1]"][1:], 1).M, rtol=1e-6)
    assert np.all(gs["M1st"] == 0) and np.all(gs["M2st"] == 0)  # no brake in this part of the run


def test_time_entries_are_hit_exactly_and_output_interval(fmu_dir):
    sc = loads("""
[simulation]
stop_time = 0.05
output_interval = 0.01
[motors.travel]
preset = "travel_kloss"
[[schedule]]
name = "start"
at = 0.0
travel = "forward"
hoist_brake = 20000.0
[[schedule]]
name = "off"
at = 0.0234
travel = "off"
""", "interval.toml")
    res = run(sc, fmu_dir=fmu_dir, progress=False)
    assert res.ok, res.message
    assert np.allclose(res.time, [0, 0.01, 0.02, 0.0234, 0.03, 0.04, 0.05], atol=1e-12)
    assert [(e.name, round(e.time, 12)) for e in res.events] == [("start", 0.0), ("off", 0.0234)]
    assert res["M1"][2] > 0 and np.all(res["M1"][3:] == 0)  # off from 0.0234 on
    assert res.steps == 51  # 50 grid steps, one of them split at 0.0234


def test_failing_fmu_call_stops_the_run_with_the_fmu_message(paper, fmu_dir, tmp_path):
    t_fail = 0.1

    def poison(t, signals):
        return {"M1": math.nan} if t >= t_fail - 1e-9 else None

    out = tmp_path / "failed.csv"
    res = run(paper, stop_time=0.3, fmu_dir=fmu_dir, progress=False, override=poison, output=out)
    assert res.status == "failed" and not res.ok
    # the FMU's own message, which instance, which call, when
    assert "non-finite input: M1 = nan" in res.message
    assert res.message.startswith("cart: fmi2DoStep at t = 0.1 s")
    assert any("non-finite input" in r.message and r.status == 3 for r in res.log)
    # the rows computed up to then are kept: the same as in an undisturbed run
    assert res.t_end == pytest.approx(t_fail) and len(res) == 101
    good = run(paper, stop_time=t_fail, fmu_dir=fmu_dir, progress=False)
    for name in ("q[4]", "v_cart", "M_coupling", "swing_deg"):
        assert np.array_equal(res[name], good[name])
    # ... and written, with a note saying so
    back = read_csv(out)
    assert len(back["time"]) == 101
    assert any("partial result" in n for n in res.notes)
    with pytest.raises(RunError, match="FAILED.*non-finite input") as info:
        res.raise_for_status()
    assert info.value.result is res


def test_failing_motor_call_names_the_motor(paper, fmu_dir):
    res = run(paper, stop_time=0.05, fmu_dir=fmu_dir, progress=False,
              override=lambda t, s: {"hoist.w": math.nan} if t >= 0.02 - 1e-9 else None)
    assert res.status == "failed"
    assert res.message.startswith("hoist: ") and "w = nan" in res.message
    assert res.t_end == pytest.approx(0.02)


def test_csv_is_written_and_reads_back(paper, fmu_dir, tmp_path):
    out = tmp_path / "sub" / "run.csv"
    res = run(paper, stop_time=0.05, fmu_dir=fmu_dir, progress=False, output=out)
    back = read_csv(out)
    assert list(back) == list(res.names)
    assert {"time", "q[4]", "v_cart", "M_coupling", "M1", "M2", "travel.M", "hoist.slip"} <= set(back)
    for name in res.names:
        assert np.allclose(back[name], res[name], rtol=1e-11, atol=1e-300), name
    assert res.units["v_cart"] == "m/s" and res.units["M1"] == "N.m" and res.units["time"] == "s"
    # the outputs list of a scenario selects the columns
    few = run(paper.replace(outputs=("v_cart", "swing_deg")), stop_time=0.01, fmu_dir=fmu_dir,
              progress=False, output=tmp_path / "few.csv")
    assert list(read_csv(tmp_path / "few.csv")) == ["time", "v_cart", "swing_deg"]
    assert few.names == ("time", "v_cart", "swing_deg")


def test_progress_bar(paper, fmu_dir, capsys):
    run(paper, stop_time=0.05, fmu_dir=fmu_dir, progress=True)
    err = capsys.readouterr().err
    assert "paper_start_lifting" in err and "100%" in err and "0.05/0.05 s simulated" in err
    run(paper, stop_time=0.05, fmu_dir=fmu_dir)  # short run, not a terminal: no bar
    assert capsys.readouterr().err == ""


def test_step_above_stability_limit_is_noted(paper):
    assert check_step(paper, DEFAULT_STEP, "jacobi") == []
    notes = check_step(paper, 0.05, "jacobi")
    assert notes and "stability limit" in notes[0]


def test_the_step_falls_back_to_the_scenario_then_the_default(paper):
    assert step_of(2e-3, paper.replace(step=5e-3)) == 2e-3
    assert step_of(None, paper.replace(step=5e-3)) == 5e-3
    assert step_of(None, paper.replace(step=None)) == DEFAULT_STEP


def test_bad_arguments(paper, fmu_dir):
    with pytest.raises(ValueError, match="step"):
        run(paper, step=-1.0, fmu_dir=fmu_dir)
    with pytest.raises(ValueError, match="algorithm"):
        run(paper, algorithm="newton", fmu_dir=fmu_dir)


def test_run_refuses_a_grid_beyond_the_limits_before_loading_an_fmu(paper, tmp_path):
    """master.run itself (not only the CLI) refuses a step below MIN_STEP and too many rows."""
    from railcart.cosim.scenarios.scenario import MAX_ROWS, MIN_STEP, ScenarioError

    with pytest.raises(ScenarioError, match="step"):
        run(paper, step=1e-300, fmu_dir=tmp_path / "nothing", build=False)
    with pytest.raises(ScenarioError, match=f"more than MAX_ROWS = {MAX_ROWS:,}"):
        run(paper, step=MIN_STEP, stop_time=1e9 * MIN_STEP, fmu_dir=tmp_path / "nothing", build=False)


def test_run_with_check_raises_on_a_failed_run(paper, fmu_dir, tmp_path):
    from railcart.cosim.results.result import RunError

    bad = paper.replace(cart={"l_min": 5.9})  # lifting: the drum winds up fully within seconds
    out = tmp_path / "partial.csv"
    with pytest.raises(RunError, match="l_min"):
        run(bad, stop_time=5.0, fmu_dir=fmu_dir, build=False, output=out, check=True)
    assert out.is_file()  # the partial result is written first
