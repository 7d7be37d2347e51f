"""ModelStructure: each output's dependencies are exactly the inputs it follows at a fixed state.

Checked against finite differences: in step mode, each input is moved and the outputs are read
again without a step; an output that changes must list that input, one that does not must not
(the cart's outputs follow from the state at the communication point; the motor's torques from
w and direction, its speed from w). Hosts like OMSimulator read these to find algebraic loops.
"""

from __future__ import annotations

from xml.etree import ElementTree as ET
from zipfile import ZipFile

from conftest import Fmu, Log


def declared(fmu_path) -> dict[str, set[str]]:
    root = ET.fromstring(ZipFile(fmu_path).read("modelDescription.xml"))
    variables = list(root.find("ModelVariables"))
    out = {}
    for u in root.find("ModelStructure").find("Outputs"):
        deps = u.get("dependencies")
        assert deps is not None, "every output lists its dependencies"
        out[variables[int(u.get("index")) - 1].get("name")] = {
            variables[int(i) - 1].get("name") for i in deps.split()}
    return out


def measured(fmu: Fmu, inputs: dict[str, tuple[float, float]], warm: dict[str, float]) -> dict[str, set[str]]:
    """For each output, the inputs whose change (a -> b, at a fixed state) changes it."""
    log = Log()
    s = fmu.initialized(log)
    reals = [v for v in fmu.md.modelVariables if v.causality == "output" and v.type == "Real"]
    bools = [v for v in fmu.md.modelVariables if v.causality == "output" and v.type == "Boolean"]

    def read():
        values = s.getReal([v.valueReference for v in reals])
        values += [float(b) for b in s.getBoolean([v.valueReference for v in bools])] if bools else []
        return dict(zip([v.name for v in reals + bools], values))

    def put(name, value):
        var = next(v for v in fmu.md.modelVariables if v.name == name)
        (s.setInteger if var.type == "Integer" else s.setReal)([var.valueReference], [type_of(var)(value)])

    for name, value in warm.items():  # a state where every input matters
        put(name, value)
    for k in range(50):
        s.doStep(k * 0.01, 0.01)
    got: dict[str, set[str]] = {n: set() for n in read()}
    for name, (a, b) in inputs.items():
        put(name, a)
        before = read()
        put(name, b)
        after = read()
        put(name, a)
        for out in got:
            if after[out] != before[out]:
                got[out].add(name)
    s.freeInstance()
    return got


def type_of(var):
    return int if var.type == "Integer" else float


def test_cart_outputs_depend_on_no_input_at_a_fixed_state(railcart_fmu, tmp_path):
    fmu = Fmu(railcart_fmu, tmp_path / "cart")
    want = declared(railcart_fmu)
    assert set(want) == {v.name for v in fmu.md.modelVariables if v.causality == "output"}
    got = measured(fmu, {"M1": (1500.0, 3000.0), "M2": (9810.0, 14000.0), "M1st": (0.0, 5000.0),
                         "M2st": (0.0, 5000.0)}, {"M1": 1500.0, "M2": 9810.0})
    assert got == want
    assert all(deps == set() for deps in want.values())


def test_motor_outputs_depend_exactly_on_the_declared_inputs(fmu_dir, tmp_path):
    """Structural dependencies: the union over states (at standstill P = M w = 0 and the slip is 1
    whatever the direction, so one state alone would miss them)."""
    path = fmu_dir / "MotorCharacteristic.fmu"
    fmu = Fmu(path, tmp_path / "motor")
    got: dict[str, set[str]] = {}
    for speed in (0.0, 12.0, -30.0):
        moves = {"w": (speed, speed + 1.0), "direction": (1, -1)}
        for out, deps in measured(fmu, moves, {"w": speed}).items():
            got.setdefault(out, set()).update(deps)
    want = declared(path)
    assert got == want
    assert want["M"] == {"w", "direction"} and want["n_motor"] == {"w"}
