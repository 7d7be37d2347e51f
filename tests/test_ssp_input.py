"""An SSP as the input of a run (railcart.cosim.scenarios.ssp_input, ``railcart simulate PATH.ssp``).

Truth: the scenario the SSP describes, written by hand (tests/data/ssp_equivalent.toml), run on the
same FMUs; the rows must be the same bit for bit. The SSPs are those ``railcart build`` writes (the
session's ``fmu_dir``), changed member by member for the refusals.
"""

from __future__ import annotations

import zipfile
from pathlib import Path

import numpy as np
import pytest

from railcart.cli import main
from railcart.cosim.engine.master import run
from railcart.cosim.scenarios import scenario as scn
from railcart.cosim.scenarios import ssp_input
from railcart.fmi import ssp
from railcart.system import DEFAULT_STEP

DATA = Path(__file__).parent / "data"
EQUIVALENT = DATA / "ssp_equivalent.toml"
STOP = 1.0  # s: the first second of the SSP's 20 s (both drives start, the payload swings)


def _same_rows(a, b) -> None:
    assert a.ok and b.ok, (a.message, b.message)
    assert a.names == b.names and len(a) == len(b) == int(round(STOP / DEFAULT_STEP)) + 1
    for name in a.names:
        assert np.array_equal(a[name], b[name]), name  # bit for bit


@pytest.mark.parametrize("build", ["pythonfmu", "standalone"])
def test_the_ssp_runs_the_rows_of_its_equivalent_scenario_on_its_own_fmus(fmu_dir, tmp_path, build):
    folder = fmu_dir / "standalone" if build == "standalone" else fmu_dir
    system = ssp_input.read(folder / ssp.ARCHIVE, tmp_path / "fmus")
    sc = system.scenario
    assert (sc.stop_time, sc.step, sc.algorithm) == (ssp.STOP_TIME, DEFAULT_STEP, "gauss-seidel")
    assert sc.travel.values["lambda_k"] == 2.5 and sc.hoist.values["i"] == 150.0 and sc.cart["W"] == 3100.0
    for model, path in system.fmus.items():  # the SSP's own FMUs: the standalone SSP, the FMUs in C
        assert path.read_bytes() == (folder / f"{model}.fmu").read_bytes()
    other = fmu_dir if build == "standalone" else fmu_dir / "standalone"
    assert system.fmus["RailCart"].read_bytes() != (other / "RailCart.fmu").read_bytes()
    got = run(sc, stop_time=STOP, fmu_dir=system.folder, build=False)
    want = run(scn.load(EQUIVALENT), stop_time=STOP, fmu_dir=fmu_dir, fmus=build)
    _same_rows(got, want)


def test_railcart_simulate_with_an_ssp_writes_the_rows_of_the_equivalent_scenario(fmu_dir, tmp_path, capsys):
    a, b = tmp_path / "ssp.csv", tmp_path / "toml.csv"
    assert main(["simulate", str(fmu_dir / ssp.ARCHIVE), "--stop-time", "0.5", "-o", str(a)]) == 0
    assert main(["simulate", str(EQUIVALENT), "--stop-time", "0.5", "-o", str(b),
                 "--fmu-dir", str(fmu_dir)]) == 0
    assert a.read_text() == b.read_text()
    assert "its FMUs RailCart.fmu, MotorCharacteristic.fmu" in capsys.readouterr().out
    assert main(["simulate", str(fmu_dir / ssp.ARCHIVE), "--fmus", "standalone"]) == 1
    assert "an SSP runs its own FMUs" in capsys.readouterr().err


def test_an_unpacked_ssp_and_an_ssv_parameter_set_on_the_build_ssp(fmu_dir, tmp_path):
    unpacked = tmp_path / "unpacked"
    with zipfile.ZipFile(fmu_dir / ssp.ARCHIVE) as z:
        z.extractall(unpacked)
    assert ssp_input.is_system(unpacked)
    plain = ssp_input.read(fmu_dir / ssp.ARCHIVE, tmp_path / "a").data
    assert ssp_input.read(unpacked, tmp_path / "b").data == plain
    assert ssp_input.read(unpacked / "SystemStructure.ssd", tmp_path / "c").data == plain
    changed = ssp_input.read(DATA / "ssp_heavier.ssv", tmp_path / "d", base=fmu_dir / ssp.ARCHIVE)
    assert changed.scenario.cart["m2"] == 12000.0  # 12 t, converted with the set's unit definition
    assert changed.scenario.travel.values["lambda_k"] == 2.2
    assert changed.scenario.schedule[0].action.hoist == 0  # hoist.direction = 0
    rest = {k: v for k, v in changed.data["cart"].items() if k != "m2"}
    assert rest == {k: v for k, v in plain["cart"].items() if k != "m2"}


# ---- refusals: one line naming the thing ------------------------------------------------------------
def _changed(src: Path, dest: Path, edit) -> Path:
    """A copy of the SSP src with its members changed by edit(members) (name -> bytes)."""
    with zipfile.ZipFile(src) as z:
        members = {n: z.read(n) for n in z.namelist()}
    edit(members)
    with zipfile.ZipFile(dest, "w") as z:
        for n, data in members.items():
            z.writestr(n, data)
    return dest


def _text(members: dict, name: str, old: str, new: str) -> None:
    text = members[name].decode()
    assert old in text
    members[name] = text.replace(old, new, 1).encode()


UNIT_T = ('<ssv:Real value="10000.0" unit="kg"/>', '<ssv:Real value="10.0" unit="t"/>')
CASES = {
    "missing FMU": (lambda m: m.pop("resources/MotorCharacteristic.fmu"),
                    ["component 'travel': its FMU 'resources/MotorCharacteristic.fmu' is neither in"]),
    "foreign FMU": (lambda m: m.update({"resources/MotorCharacteristic.fmu": m["resources/RailCart.fmu"]}),
                    ["component 'travel'", "FMU of model 'RailCart'", "not MotorCharacteristic"]),
    "unknown parameter": (lambda m: _text(m, "resources/cart.ssv", 'name="m2"', 'name="mass2"'),
                          ["cart.ssv: cart.mass2: RailCart.fmu has no variable 'mass2'"]),
    "connection": (lambda m: _text(m, "SystemStructure.ssd", 'startElement="hoist" startConnector="M" '
                                   'endElement="cart" endConnector="M2"', 'startElement="hoist" '
                                   'startConnector="M" endElement="cart" endConnector="M1"'),
                   ["connection hoist.M -> cart.M1: the master does not make it"]),
    "undefined unit": (lambda m: _text(m, "resources/cart.ssv", *UNIT_T),
                       ["cart.m2 = 10.0 t: unit 't' has no definition", "give the value in 'kg'"]),
    "unit of another quantity": (lambda m: _text(m, "resources/cart.ssv", UNIT_T[0],
                                                 '<ssv:Real value="10.0" unit="m"/>'),
                                 ["cart.m2 = 10.0 m: unit 'm' is not a unit of the variable's quantity "
                                  "('kg')"]),
    "wrong type": (lambda m: _text(m, "resources/cart.ssv", UNIT_T[0], '<ssv:Integer value="10000"/>'),
                   ["cart.m2: is ssv:Integer, but the FMU's variable is Real"]),
    "bad value": (lambda m: _text(m, "resources/cart.ssv", UNIT_T[0], '<ssv:Real value="-5.0" unit="kg"/>'),
                  ["cart.m2 = -5.0"]),
    "model exchange": (lambda m: _text(m, "SystemStructure.ssd", 'name="cart" type=',
                                       'name="cart" implementation="ModelExchange" type='),
                       ["component 'cart' has implementation = 'ModelExchange'"]),
    "start time": (lambda m: _text(m, "SystemStructure.ssd", 'startTime="0.0"', 'startTime="1.0"'),
                   ["DefaultExperiment startTime = 1.0: the master starts at 0 s"]),
}


@pytest.mark.parametrize("case", CASES)
def test_an_ssp_the_master_cannot_run_is_refused_in_one_line(fmu_dir, tmp_path, case, capsys):
    edit, fragments = CASES[case]
    bad = _changed(fmu_dir / ssp.ARCHIVE, tmp_path / "bad.ssp", edit)
    with pytest.raises(ssp_input.SSPError) as info:
        ssp_input.read(bad, tmp_path / "fmus")
    text = str(info.value)
    assert "\n" not in text and str(bad) in text
    for f in fragments:
        assert f in text
    assert main(["simulate", str(bad), "-o", str(tmp_path / "r.csv")]) == 1
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and err.startswith("railcart simulate: error: ") and fragments[0] in err
    assert not (tmp_path / "r.csv").exists()


def test_tool_parts_of_an_ssp_the_master_does_not_need_are_accepted(fmu_dir, tmp_path):
    """A connection's geometry (what an SSP editor draws) changes nothing; a transformation is refused."""
    geometry = '<ssd:ConnectionGeometry pointsX="1.0" pointsY="2.0"/></ssd:Connection>'
    drawn = _changed(fmu_dir / ssp.ARCHIVE, tmp_path / "drawn.ssp", lambda m: _text(
        m, "SystemStructure.ssd", 'endConnector="M2"/>', f'endConnector="M2">{geometry}'))
    plain = ssp_input.read(fmu_dir / ssp.ARCHIVE, tmp_path / "a").data
    assert ssp_input.read(drawn, tmp_path / "b").data == plain
    scaled = _changed(fmu_dir / ssp.ARCHIVE, tmp_path / "scaled.ssp", lambda m: _text(
        m, "SystemStructure.ssd", 'endConnector="M2"/>',
        'endConnector="M2"><ssc:LinearTransformation factor="2.0"/></ssd:Connection>'))
    with pytest.raises(ssp_input.SSPError, match="connection hoist.M -> cart.M2: the master passes values "
                                                 "unchanged"):
        ssp_input.read(scaled, tmp_path / "c")
