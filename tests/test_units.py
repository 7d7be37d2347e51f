"""Values typed with a unit (railcart.quantity): exact where the factor is rational, refused by name
when the dimension differs, the same runs as the plain numbers to the bit, in --set, scenario,
study and optimization files; pint only when a value has a unit; the FMUs' DisplayUnits."""

from __future__ import annotations

import math
import os
import random
import subprocess
import sys
from decimal import Decimal, getcontext
from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description
from fmpy.validation import validate_fmu

from railcart.cosim.engine import master
from railcart.cosim.scenarios import scenario as scn
from railcart.cosim.scenarios import settings
from railcart.cosim.scenarios.scenario import ScenarioError
from railcart.fmi.units import DISPLAY_UNITS
from railcart.physics import motor
from railcart.physics import parameters as par
from railcart.quantity import QuantityError, in_unit, pint_form, registry
from railcart.study import optimization, spec

ROOT = Path(__file__).resolve().parents[1]
#: pi to 60 digits (independent of pint's constant)
PI = Decimal("3.14159265358979323846264338327950288419716939937510582097494459")


def _sc():
    return scn.load("paper_start_lifting")


# ---- the conversion ---------------------------------------------------------------------------
def test_plain_numbers_and_plain_texts_are_unchanged_to_the_bit():
    assert in_unit(5000, "kg", "m2") == 5000 and type(in_unit(5000, "kg", "m2")) is int
    for text in ("5000", "0.1", "1e-7", "-2.5", "6.000000000000001"):
        assert in_unit(text, "kg", "m2") == float(text)
    assert in_unit(True, "kg", "m2") is True  # not a number: left to the caller's checks


def test_rational_factors_are_exact_where_float_arithmetic_is_not():
    assert in_unit("5t", "kg", "m2") == 5000.0 and in_unit("10 t", "kg", "m2") == 10000.0
    assert in_unit("600cm", "m", "L") == 6.0
    assert 35 * 0.01 != 0.35 and in_unit("35cm", "m", "L") == 0.35  # the naive product is off by one ulp
    rng = random.Random(7)
    for _ in range(300):  # any decimal in cm, mm, ms, kN.m: the float nearest to the exact value
        digits = f"{rng.randint(0, 10**6)}.{rng.randint(0, 999):03d}"
        for unit, target, div in (("cm", "m", 100), ("mm", "m", 1000), ("ms", "s", 1000),
                                  ("kN.m", "N.m", Fraction(1, 1000)), ("t", "kg", Fraction(1, 1000))):
            assert in_unit(f"{digits} {unit}", target, "x") == float(Fraction(digits) / div), (digits, unit)


def test_factors_with_pi_give_the_float_nearest_to_the_exact_value():
    getcontext().prec = 60
    assert in_unit("180deg", "rad", "q[6]") == math.pi
    for n in ("1500", "1430", "1", "0.5", "2999.99"):
        exact = Decimal(n) * PI / 30
        assert in_unit(f"{n} rpm", "rad/s", "dq[1]") == float(exact), n
        assert in_unit(f"{n} deg", "rad", "q[6]") == float(Decimal(n) * PI / 180), n
    assert in_unit("1500rpm", "rpm", "n_0") == 1500.0  # the identity where the unit is declared in rpm


@pytest.mark.parametrize("text,unit,words", [
    ("5m", "kg", ("5 m is a length", "m2 is a mass in kg")),
    ("5m", "1", ("5 m is a length", "dimensionless")),
    ("10deg", "1", ("10 deg is an angle", "dimensionless")),
    ("2 Hz", "rad/s", ("a frequency", "an angular speed in rad/s")),
    ("1e7 N.m", "N.m/rad", ("a torque", "a torsional stiffness in N.m/rad")),
    ("3kNm", "N.m", ("write kN.m or kN*m",)),
    ("5 furlongs_per_pint", "kg", ("pint cannot read the unit",)),
    ("heavy", "kg", ("must be a number or a number with a unit",)),
])
def test_a_value_of_another_dimension_is_refused_naming_value_variable_and_unit(text, unit, words):
    with pytest.raises(QuantityError) as info:
        in_unit(text, unit, "m2")
    message = str(info.value)
    assert "\n" not in message and "m2" in message
    for w in words:
        assert w in message, message


@pytest.mark.parametrize("text", ["1e400 kg", "1e401 kg", "5 m**99999999", "5 kg**0.5", "5 (kg", "5 kg/0",
                                  "5 kg; import os", "5 kg^2^3^4^5^6^7", "5 kg**1e308", "1" * 200 + " kg",
                                  "5 kg\x00", "5 __class__", "nan kg", "5 kg**(9**9)"])
def test_hostile_texts_are_refused_at_once_in_one_line(text):
    """Neither a traceback nor a long computation (pint would raise 9 to the 9th to the ...)."""
    import time

    registry()  # built once per process (about 1 s): not the text's cost
    started = time.perf_counter()
    with pytest.raises(QuantityError) as info:
        in_unit(text, "kg", "m2")
    assert time.perf_counter() - started < 1.0
    assert "\n" not in str(info.value) and "m2 is a mass in kg" in str(info.value), str(info.value)


@pytest.mark.parametrize("text,unit,value", [
    ("3kN.m", "N.m", 3000.0), ("3 kN*m", "N.m", 3000.0), ("3 kN m", "N.m", 3000.0),
    ("2 kg.m2", "kg.m2", 2.0), ("2 kg*m**2", "kg.m2", 2.0), ("9.81 m/s2", "m/s2", 9.81),
    ("2e3 kN.m/rad", "N.m/rad", 2e6), ("94%", "1", 0.94), ("1 min", "s", 60.0), ("2 tonne", "kg", 2000.0),
])
def test_the_documented_spellings(text, unit, value):
    assert in_unit(text, unit, "x") == value


# ---- where users type values ------------------------------------------------------------------
def test_set_items_with_units():
    sc = settings.apply(_sc(), ["m2=10t", "cart.L=600cm", "travel.n_0=1500rpm", "q[6]=2deg",
                                "simulation.step=0.5ms", "schedule.hoist stop.hoist_brake=20kN.m"])
    assert sc.cart["m2"] == 10000.0 and sc.cart["L"] == 6.0 and sc.step == 0.0005
    assert motor.REAL_BY_NAME["n_0"].unit == "rpm" and sc.travel.values["n_0"] == 1500.0
    assert sc.initial["q[6]"] == float(2 * PI / 180)
    assert next(e for e in sc.schedule if e.name == "hoist stop").action.hoist_brake == 20000.0
    assert settings.apply(_sc(), ["m2=10t"]) == settings.apply(_sc(), ["m2=10000"])


@pytest.mark.parametrize("item,words", [
    ("m2=5m", ("--set m2=5m", "5 m is a length", "cart.m2 is a mass in kg")),
    ("travel.lambda_k=5m", ("--set travel.lambda_k=5m", "lambda_k is dimensionless")),
    ("travel.eta=5m", ("eta is dimensionless",)),
    ("q[4]=3s", ("3 s is a time", "is a length in m")),
    ("m2=2000t", ("outside its range",)),  # converted first, then checked as any value
])
def test_set_items_of_another_dimension_are_refused(item, words):
    with pytest.raises(ScenarioError) as info:
        settings.apply(_sc(), [item])
    for w in words:
        assert w in str(info.value), str(info.value)


def test_scenario_files_take_strings_with_units():
    text = (ROOT / "examples" / "scenarios" / "full_cycle.toml").read_text()
    plain = scn.loads(text, "full_cycle.toml")
    united = scn.loads(text.replace("travel_brake = 3000.0", 'travel_brake = "3kN.m"')
                       .replace('"q[4] >= 6.0"', '"q[4] >= 600 cm"'), "full_cycle.toml")
    assert text.count("travel_brake = 3000.0") == 1 and text.count('"q[4] >= 6.0"') == 1
    assert united == plain
    with pytest.raises(ScenarioError, match=r"6 kg is a mass; q\[4\] is a length in m"):
        scn.parse_condition("q[4] >= 6 kg")
    speed = scn.parse_condition("travel.n_motor > 157.07963267948966 rad/s").value  # n_motor is in rpm
    assert speed == pytest.approx(1500, rel=1e-15)
    assert scn.parse_condition("swing_deg < 0.5 deg").value == 0.5


STUDY = """
name = "units"
scenario = "full_cycle"
[parameters]
cart.m2 = ["2t", 5000.0, "10 t"]
[[cases]]
name = "soft brake"
"schedule.travel stop.travel_brake" = "2.5 kN.m"
"""


def test_study_values_ranges_and_cases_with_units():
    st = spec.loads(STUDY)
    assert st.grid == {"cart.m2": [2000.0, 5000.0, 10000.0]}
    assert [r.scenario.cart["m2"] for r in st.runs] == [2000.0, 5000.0, 10000.0]
    assert all(r.values["schedule.travel stop.travel_brake"] == 2500.0 for r in st.runs)
    mc = spec.loads('name = "u"\nscenario = "full_cycle"\n[design]\nkind = "monte_carlo"\nsamples = 4\n'
                    '[parameters]\ncart.m2 = { distribution = "uniform", min = "8 t", max = "12t" }\n')
    assert (mc.distributions["cart.m2"].a, mc.distributions["cart.m2"].b) == (8000.0, 12000.0)
    with pytest.raises(spec.StudyError, match=r"cart\.m2\[0\] = '2m': 2 m is a length; cart\.m2 is a mass"):
        spec.loads(STUDY.replace('"2t"', '"2m"'))
    with pytest.raises(spec.StudyError, match="lists a value twice"):
        spec.loads(STUDY.replace("5000.0", '"2000 kg"'))


def test_optimization_bounds_and_constraints_with_units():
    text = (ROOT / "examples" / "optimizations" / "soft_start_coupling.toml").read_text()
    plain = optimization.loads(text)
    united = optimization.loads(text.replace("cart.c1 = { min = 2.0e6, max = 3.0e7 }",
                                         'cart.c1 = { min = "2e3 kN.m/rad", max = "30 MN.m/rad" }')
                            .replace("t_stop = { max = 22.0 }", 't_stop = { max = "22000 ms" }'))
    assert [(v.name, v.lo, v.hi) for v in united.variables] == [(v.name, v.lo, v.hi) for v in plain.variables]
    assert united.constraints == plain.constraints
    with pytest.raises(optimization.OptimizationError, match="a torsional stiffness in N.m/rad"):
        optimization.loads(text.replace("max = 3.0e7", 'max = "3e4 kN.m"'))


# ---- the runs: the same to the bit ------------------------------------------------------------
@pytest.mark.parametrize("fmus", ["pythonfmu", "standalone"])
def test_a_run_with_m2_10t_is_the_run_with_m2_10000_to_the_bit(fmu_dir, fmus):
    runs = [master.run(settings.apply(_sc(), [item]), stop_time=0.5, fmu_dir=fmu_dir, fmus=fmus,
                       progress=False, check=True) for item in ("m2=10t", "m2=10000")]
    assert runs[0].table.dtype == runs[1].table.dtype and len(runs[0].table) == 501
    assert runs[0].table.tobytes() == runs[1].table.tobytes()
    assert runs[0].table["rope_tension"][0] > 9e4  # 10 t hanging: it is the heavy payload


def test_the_command_line_run_with_a_unit_equals_the_plain_one(fmu_dir, tmp_path, capsys):
    from railcart.cli import main

    files = []
    for k, item in enumerate(("m2=10t", "m2=10000")):
        out = tmp_path / f"run{k}.csv"
        assert main(["simulate", "paper_start_lifting", "--stop-time", "0.5", "--set", item, "-o", str(out),
                     "--fmu-dir", str(fmu_dir)]) == 0
        files.append(out.read_bytes())
    assert files[0] == files[1] and files[0].count(b"\n") == 502
    capsys.readouterr()
    refused = main(["simulate", "paper_start_lifting", "--set", "m2=5m", "--fmu-dir", str(tmp_path / "none")])
    assert refused != 0 and not (tmp_path / "none").exists()
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--set m2=5m" in err[0] and "a mass in kg" in err[0], err


def test_plain_values_do_not_import_pint():
    """A run's preparation with plain --set values loads no pint (its import costs 1-3 s here)."""
    code = ("from railcart.cosim.scenarios import scenario; from railcart.cosim.scenarios import settings\n"
            "sc = settings.apply(scenario.load('paper_start_lifting'), ['m2=5000', 'cart.L=6'])\n"
            "from railcart.study import spec; spec.load('coupling_load')\n"
            "import sys, json; print(json.dumps(['pint' in sys.modules]))\n"
            "settings.apply(sc, ['m2=5t']); print(json.dumps(['pint' in sys.modules]))")
    env = {**os.environ, "PYTHONPATH": str(ROOT / "src")}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, check=True,
                         cwd=ROOT).stdout.split()
    assert out == ["[false]", "[true]"]


# ---- the FMUs' DisplayUnits -------------------------------------------------------------------
def test_display_unit_factors_are_pints_conversions():
    ureg = registry()
    for unit, shown in DISPLAY_UNITS.items():
        for name, factor in shown.items():
            exact = ureg.Quantity(Fraction(1), pint_form(unit)).to(pint_form(name)).magnitude
            assert factor == float(exact), (unit, name, factor, float(exact))


@pytest.mark.parametrize("model", ["RailCart", "MotorCharacteristic"])
def test_the_built_fmus_declare_display_units_and_both_builds_agree(fmu_dir, model):
    fmus = [fmu_dir / f"{model}.fmu", fmu_dir / "standalone" / f"{model}.fmu"]
    described = []
    for fmu in fmus:
        assert validate_fmu(str(fmu)) == [], fmu
        md = read_model_description(str(fmu))
        units = {u.name: {d.name: d.factor for d in u.displayUnits} for u in md.unitDefinitions}
        shown = {v.name: v.displayUnit for v in md.modelVariables if v.displayUnit}
        for name, display in shown.items():
            unit = next(v.unit for v in md.modelVariables if v.name == name)
            assert display in units[unit], (name, unit, display)
        for unit, displays in units.items():
            assert displays == DISPLAY_UNITS.get(unit, {}), unit
        described.append((units, shown))
    assert described[0] == described[1]
    units, shown = described[0]
    expected = {"RailCart": {"m2": "t", "q[6]": "deg", "M_coupling": "kN.m", "dq[1]": "rpm"},
                "MotorCharacteristic": {"w": "rpm", "P": "kW"}}[model]
    assert expected.items() <= shown.items()


def test_a_display_unit_that_the_unit_does_not_have_is_refused_by_the_builder(fmu_dir):
    """The builder checks each Var.display_unit against DISPLAY_UNITS (a power shown in rpm: no)."""
    import dataclasses
    import zipfile

    from railcart.docgen import model_class
    from railcart.fmi.builder import complete_model_description

    cls = model_class(ROOT, "MotorCharacteristic")
    xml = zipfile.ZipFile(fmu_dir / "MotorCharacteristic.fmu").read("modelDescription.xml")
    complete_model_description(xml, cls, {})  # as built: fine

    class Wrong(cls):
        VARIABLES = tuple(dataclasses.replace(v, display_unit="rpm") if v.name == "P" else v
                          for v in cls.VARIABLES)

    with pytest.raises(ValueError, match="display unit 'rpm' is not a DisplayUnit of 'W'"):
        complete_model_description(xml, Wrong, {})


def test_parameter_units_are_units_pint_reads():
    """Every declared unit of a parameter, start value and signal is one in_unit converts to."""
    units = {p.unit for p in par.BY_NAME.values()} | {p.unit for p in motor.REAL_PARAMETERS}
    units |= {u for _, _, u in par.START_BOUNDS.values()}
    from railcart.cosim.scenarios.signals import known_units

    units |= set(known_units(motors=True).values()) - {""}
    ureg = registry()
    for u in sorted(units):
        ureg.Quantity(1, pint_form(u))  # raises on a unit pint cannot read
    assert np.isclose(in_unit("1 kW", "W", "P"), 1000.0)
