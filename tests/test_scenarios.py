"""Scenario files: the shipped ones parse and run, bad ones are refused with file, key and value,
and the brake scenario stops the cart and holds it."""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pytest

from railcart.cosim import ScenarioError, load, loads, run
from railcart.cosim.results.report import summarize
from railcart.cosim.scenarios.scenario import find, scenario_folder
from railcart.physics import motor
from railcart.physics.parameters import DEFAULTS

FOLDER = Path(__file__).resolve().parents[1] / "examples" / "scenarios"
FILES = sorted(FOLDER.glob("*.toml"))


def test_the_shipped_scenarios_are_found():
    assert scenario_folder().resolve() == FOLDER
    assert {f.stem for f in FILES} >= {"paper_start_lifting", "full_cycle", "start_lowering"}
    assert find("full_cycle") == FOLDER / "full_cycle.toml"
    with pytest.raises(ScenarioError, match="no such scenario file.*full_cycle"):
        find("no_such_scenario")


@pytest.mark.parametrize("path", FILES, ids=[f.stem for f in FILES])
def test_scenario_file_parses_and_runs(path, fmu_dir):
    sc = load(path)
    assert sc.name == path.stem and sc.path == path
    assert sc.stop_time > 1.0 and sc.description
    for drive in sc.drives().values():
        assert drive.preset in motor.PRESETS
        if drive.is_converter:  # stateful: tests/test_vfd.py
            continue
        # the torque the master will apply at standstill is the preset's formula, reduced
        d = drive.physics()
        M0 = float(d.characteristic.torque(0.0))
        assert drive.torque_at(0.0, 1) == pytest.approx(d.i * d.eta * M0)
    res = run(sc, stop_time=0.2, fmu_dir=fmu_dir, progress=False)
    assert res.ok, res.message
    assert res.t_end == pytest.approx(0.2)
    if sc.output_interval is None:
        assert len(res) == 201  # every 1 ms communication point
    first = res.events[0]
    assert first.time == 0.0
    # what the entries at t = 0 switch on moves: the cart forward or back, the drum up or down
    start = [e.action for e in sc.schedule if e.at == 0.0]
    travel = next((a.travel for a in start if a.travel is not None), 0)
    hoist = next((a.hoist for a in start if a.hoist is not None), 0)
    assert travel or hoist
    if travel:
        assert np.sign(res["v_cart"][-1]) == travel
    if hoist:
        assert np.sign(res["v_hoist"][-1]) == hoist


def test_readme_example_parses_and_runs(fmu_dir):
    text = (FOLDER / "README.md").read_text()
    block = re.search(r"```toml\n(.*?)```", text, re.S).group(1)
    sc = loads(block, "README.md")
    assert sc.name == "short_trip" and sc.hoist is None
    res = run(sc, stop_time=0.1, fmu_dir=fmu_dir, progress=False)
    assert res.ok, res.message
    assert abs(res["v_hoist"]).max() < 1e-6  # the drum is held by the hoist brake


BASE = """
[simulation]
stop_time = 1.0
[motors.travel]
preset = "travel_kloss"
[[schedule]]
name = "start"
at = 0.0
travel = "forward"
"""

# (change, fragments the message must contain: the key and the value, and what is wrong)
BAD = [
    (lambda s: s.replace("[simulation]", "[simulaton]"),
     ["simulaton", "unknown key", "did you mean simulation"]),
    (lambda s: s.replace("stop_time = 1.0", "step = 0.001"), ["simulation.stop_time is missing"]),
    (lambda s: s.replace("stop_time = 1.0", "stop_time = -1"), ["simulation.stop_time = -1", "> 0"]),
    (lambda s: s.replace("stop_time = 1.0", 'stop_time = "long"'),
     ["simulation.stop_time = 'long'", "number"]),
    (lambda s: s.replace("stop_time = 1.0", 'stop_time = 1.0\nalgorithm = "newton"'),
     ["simulation.algorithm = 'newton'", "gauss-seidel, jacobi"]),
    (lambda s: s.replace("stop_time = 1.0", "stop_time = 1.0\nstep = 2.0"), ["simulation.step = 2.0"]),
    (lambda s: s.replace("stop_time = 1.0", "stop_time = 1.0\ntolerance = 2.0"),
     ["simulation.tolerance = 2.0"]),
    (lambda s: s.replace("stop_time = 1.0", "stop_time = 1.0\nstep = 0.002\noutput_interval = 0.003"),
     ["simulation.output_interval = 0.003", "multiple of the step"]),
    (lambda s: s.replace("stop_time = 1.0", 'stop_time = 1.0\noutputs = ["v_kart"]'),
     ["simulation.outputs[0] = 'v_kart'", "did you mean v_cart"]),
    (lambda s: s.replace("travel_kloss", "travel_klos"),
     ["motors.travel.preset = 'travel_klos'", "unknown preset", "travel_kloss"]),
    (lambda s: s.replace('preset = "travel_kloss"', 'preset = "travel_kloss"\neta = 1.5'),
     ["motors.travel.eta = 1.5", "<= 1"]),
    (lambda s: s.replace('preset = "travel_kloss"', 'preset = "travel_kloss"\ncharacteristic = "quadratic"'),
     ["motors.travel.characteristic = 'quadratic'", "kloss"]),
    (lambda s: s.replace('preset = "travel_kloss"',
                         'preset = "travel_kloss"\ncharacteristic = "table"\ntable = "0:10, 0:5"'),
     ["motors.travel.table = '0:10, 0:5'", "increase"]),
    (lambda s: s.replace('preset = "travel_kloss"', 'preset = "travel_kloss"\nspeed = 3'),
     ["motors.travel.speed = 3", "unknown key"]),
    (lambda s: s + "[cart]\nm1 = -5\n", ["cart.m1 = -5", "parameter m1 = -5"]),
    (lambda s: s + "[cart]\nmass = 5\n", ["cart.mass = 5", "unknown key"]),
    (lambda s: s + "[cart]\nL = 20.0\n", ["cart.L = 20.0", "l_max"]),
    (lambda s: s + '[initial]\n"q[7]" = 1.0\n', ["initial.q[7] = 1.0", "unknown start value"]),
    (lambda s: s + '[[schedule]]\nname = "stop"\nwhen = "speed >= 1"\ntravel = "off"\n',
     ["schedule[1] ('stop').when = 'speed >= 1'", "unknown output 'speed'"]),
    (lambda s: s + '[[schedule]]\nname = "stop"\nwhen = "q[4] = 6"\ntravel = "off"\n',
     ["schedule[1] ('stop').when = 'q[4] = 6'", "<="]),
    (lambda s: s + '[[schedule]]\nname = "stop"\nat = 1\nwhen = "q[4] >= 6"\ntravel = "off"\n',
     ["schedule[1] ('stop')", "exactly one trigger"]),
    (lambda s: s + '[[schedule]]\nname = "x"\nat = 0.5\n', ["schedule[1] ('x')", "switches nothing"]),
    (lambda s: s + '[[schedule]]\nname = "stop"\nat = 0.5\nafter = "go"\ntravel = "off"\n',
     ["schedule[1].after = 'go'", "no entry of that name"]),
    (lambda s: s + '[[schedule]]\nname = "start"\nat = 0.5\ntravel = "off"\n',
     ["name = 'start'", "more than one entry"]),
    (lambda s: s.replace('travel = "forward"', 'travel = "sideways"'),
     ["schedule[0] ('start').travel = 'sideways'", "forward"]),
    (lambda s: s.replace('travel = "forward"', 'travel = "forward"\nhoist = "lift"'),
     ["schedule[0].hoist", "there is no [motors.hoist]"]),
    (lambda s: s.replace("at = 0.0", "at = -1.0"), ["schedule[0] ('start').at = -1.0", ">= 0"]),
    (lambda s: s.replace('travel = "forward"', 'travel = "forward"\ntravel_brake = -5'),
     ["travel_brake = -5", ">= 0"]),
    (lambda s: s.split("[[schedule]]")[0], ["schedule = []", "[[schedule]]"]),
    (lambda s: s + "this is = not toml [", ["not valid TOML", "line"]),
    # the name names the output files; the grid is bounded (scenario.MIN_STEP, MAX_ROWS)
    (lambda s: 'name = "../../x"\n' + s, ["name = '../../x'", "path separator '/'"]),
    (lambda s: 'name = "/tmp/x"\n' + s, ["name = '/tmp/x'", "path separator '/'"]),
    (lambda s: 'name = "a\\u0000b"\n' + s, ["name = 'a\\x00b'", "control character U+0000"]),
    (lambda s: s.replace("stop_time = 1.0", "stop_time = 1.0\nstep = 1e-300"),
     ["simulation.step = 1e-300", "MIN_STEP = 1e-06 s"]),
    (lambda s: s.replace("stop_time = 1.0", "stop_time = 1e6\nstep = 1e-3"),
     ["simulation.step = 0.001", "1e+09 rows", "MAX_ROWS = 1,000,000"]),
    # values the FMU refuses (ranges of railcart.physics.parameters / motor: helper h2)
    (lambda s: s + "[cart]\nsolver = 9\n", ["cart.solver = 9", "solver"]),
    (lambda s: s + "[cart]\ndefault_tolerance = 1e300\n", ["cart.default_tolerance = 1e+300"]),
    (lambda s: s + "[cart]\nR = 1e300\n", ["cart.R = 1e+300"]),
    (lambda s: s + '[initial]\n"q[6]" = 2\n', ['initial."q[6]" = 2.0', "q[6]"]),
    (lambda s: s.replace('preset = "travel_kloss"', 'preset = "travel_kloss"\nlambda_k = 1e300'),
     ["motors.travel.lambda_k = 1e+300", "lambda_k"]),
]


def test_base_scenario_is_valid():
    sc = loads(BASE, "base.toml")
    assert sc.stop_time == 1.0 and sc.schedule[0].action.travel == 1


@pytest.mark.parametrize("change,fragments", BAD, ids=[f[1][0][:40] for f in BAD])
def test_bad_scenario_file_names_file_key_and_value(tmp_path, change, fragments):
    path = tmp_path / "bad_scenario.toml"
    path.write_text(change(BASE))
    with pytest.raises(ScenarioError) as info:
        load(path)
    msg = str(info.value)
    assert msg.startswith(f"{path}: "), msg
    for frag in fragments:
        assert frag in msg, f"{frag!r} not in {msg!r}"


def test_scenario_error_is_a_value_error_and_cli_reports_it(tmp_path, capsys):
    from railcart.cli import main

    path = tmp_path / "typo.toml"
    path.write_text(BASE.replace("travel_kloss", "travel_klos"))
    assert issubclass(ScenarioError, ValueError)
    assert main(["simulate", str(path), "-o", str(tmp_path / "x.csv")]) == 1
    err = capsys.readouterr().err
    assert "railcart simulate: error:" in err and "travel_klos" in err and str(path) in err
    assert not (tmp_path / "x.csv").exists()


# ---- the brake scenario -------------------------------------------------------------------
#: the run is cut 4.5 s (one swing period at 5 m of rope) after the stop at about 12.5 s: it covers
#: the brake's work, the payload's first swing out and back against the held cart
FULL_CYCLE_STOP = 17.0
#: backward speed allowed: the held cart rocks on the elastic driveline (c1, c2, c3 in series,
#: 4.2e6 N/m at the cart) by a few mm/s under the swinging payload. A brake that let the
#: payload pull the cart back would give tenths of a m/s: (m2 g sin 5 deg - W)/(m1 + m2) =
#: 0.35 m/s2 over half a swing period of 2.2 s.
TINY = 0.01  # m/s, 2 % of the travel speed


@pytest.fixture(scope="module")
def full_cycle(fmu_dir):
    sc = load("full_cycle")
    res = run(sc, stop_time=FULL_CYCLE_STOP, fmu_dir=fmu_dir, progress=False)
    assert res.ok, res.message
    return sc, res


def held_violations(res, t_from: float) -> list[str]:
    """What contradicts "the brake holds the cart at rest" from t_from on: a backward speed
    beyond TINY, travel beyond the elastic deflection of the held driveline (2 F/k with the
    largest horizontal pull of the payload plus the travel resistance, stiffness c1..c3 in
    series reduced to the cart), the brake not holding."""
    t, v, q4 = res.time, res["v_cart"], res["q[4]"]
    hold = t >= t_from
    out = []
    if v[hold].min() < -TINY:
        out.append(f"backward at {v[hold].min():.4f} m/s")
    k_cart = 1 / (1 / DEFAULTS["c1"] + 1 / DEFAULTS["c2"] + 1 / DEFAULTS["c3"]) / DEFAULTS["r"] ** 2
    phi = math.radians(np.max(np.abs(res["swing_deg"][hold])))
    bound = 2 * (DEFAULTS["m2"] * DEFAULTS["g"] * math.sin(phi) + DEFAULTS["W"]) / k_cart
    if np.ptp(q4[hold]) > bound:
        out.append(f"moved {np.ptp(q4[hold]) * 1e3:.1f} mm > {bound * 1e3:.1f} mm")
    if not np.all(res["brake_holding"][hold] == 1):
        out.append("brake not holding")
    return out


def test_full_cycle_brakes_to_standstill_without_reverse_motion(full_cycle):
    sc, res = full_cycle
    t, v, q4 = res.time, res["v_cart"], res["q[4]"]
    stop = next(e for e in res.events if e.name == "travel stop")
    entry = next(e for e in sc.schedule if e.name == "travel stop")
    # the condition fired at the first communication point past 6 m, with the travel speed
    k = int(np.searchsorted(t, stop.time - 1e-9))
    assert q4[k] >= entry.when.value and q4[k - 1] < entry.when.value
    assert v[k] > 0.4  # it was travelling at speed
    after = t >= stop.time
    assert np.all(res["M1"][after][1:] == 0) and np.all(res["M1st"][after][1:] == 3000.0)
    # no reverse motion: through braking and holding the cart never runs back
    assert v.min() >= -TINY, f"v_cart down to {v.min():.4f} m/s at t = {t[np.argmin(v)]:.2f} s"
    # the brake holds from some time on to the end, and the cart is at rest then
    s = summarize(res, sc.cart_values())
    assert s.brake_held and s.t_stop is not None and s.t_stop < stop.time + 1.0
    assert held_violations(res, s.t_stop) == []
    hold = t >= s.t_stop
    assert np.all(res["dq[1]"][hold] == 0.0)  # the braked shaft stands still
    assert np.max(np.abs(v[t >= s.t_stop + 0.5])) < TINY
    assert q4[-1] - 6.0 < 0.2  # it stopped close to where the brake was applied
    # the brake moment stays within what the brake can give, and the payload still swings
    assert np.max(np.abs(res["M_brake"][hold])) < 3000.0
    assert np.max(np.abs(res["swing_deg"][hold])) > 2.0


def test_full_cycle_summary_reports_the_stop(full_cycle):
    sc, res = full_cycle
    lines = "\n".join(summarize(res, sc.cart_values()).lines())
    assert "brake holds to the end" in lines and "stopped (brake holding from then on)" in lines
    assert "residual swing after the stop" in lines


def test_a_released_brake_lets_the_payload_pull_the_cart_back(fmu_dir):
    """The checks above can fail: a stop from 0.5 m/s by the brake (3000 N.m), which is kept
    on or released after 1 s, when the payload swings out; released, it pulls the cart back."""
    v0, r = 0.5, DEFAULTS["r"]
    text = f"""
name = "brake_released"
[simulation]
stop_time = 6.0
[cart]
L = 5.0
[initial]
"dq[1]" = {v0 / r}
"dq[2]" = {v0 / r}
"dq[3]" = {v0 / r}
"dq[4]" = {v0}
[[schedule]]
name = "brake"
at = 0.0
travel_brake = 3000.0
hoist_brake = 20000.0
[[schedule]]
name = "release"
at = 1.0
travel_brake = RELEASE
"""
    kept = run(loads(text.replace("RELEASE", "3000.0")), step=2e-3, fmu_dir=fmu_dir, progress=False)
    released = run(loads(text.replace("RELEASE", "0.0")), step=2e-3, fmu_dir=fmu_dir, progress=False)
    assert kept.ok and released.ok
    assert held_violations(kept, 0.5) == []
    problems = held_violations(released, 0.5)
    assert any(p.startswith("backward") for p in problems) and any(p.startswith("moved") for p in problems)
