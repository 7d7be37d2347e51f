"""railcart.system, the one definition of the cart system: nobody keeps a copy, and the FMUs and the
master's columns agree with it."""

from __future__ import annotations

from fmpy import read_model_description

from railcart import system
from railcart.cosim.engine.master import Master
from railcart.cosim.results.result import INPUT_COLUMNS
from railcart.cosim.scenarios import scenario


def test_the_system_is_defined_once():
    """No other module keeps its own copy of the system's names (they import railcart.system)."""
    import re
    from pathlib import Path

    names = ("MODELS", "DRIVES", "CART_INPUTS", "MOTOR_INPUTS", "MOTOR_OUTPUTS", "SHAFT", "BRAKE",
             "DEFAULT_STEP", "PARTS", "CONNECTIONS", "OPERATING_STATE")
    pattern = re.compile(rf"^({'|'.join(names)})\s*(:[^=]*)?=", re.M)
    root = Path(system.__file__).resolve().parents[2]
    copies = [f"{f.relative_to(root)}: {m.group(1)}" for folder in ("src", "benchmarks", "crosscheck")
              for f in (root / folder).rglob("*.py") if f.name != "system.py"
              for m in pattern.finditer(f.read_text())]
    assert copies == []
    assert INPUT_COLUMNS == ("time", *system.CART_INPUTS)


def test_the_connections_are_the_shafts():
    """Per drive: the cart's shaft speed to the motor's w, the motor's M to the cart's torque input;
    the brakes and directions are what no connection drives (the operating state)."""
    for role in system.DRIVES:
        w, M = system.SHAFT[role]
        assert ((system.CART, w), (role, "w")) in system.CONNECTIONS
        assert ((role, "M"), (system.CART, M)) in system.CONNECTIONS
        assert system.OPERATING_STATE[role] == {"direction": 1}
    assert len(system.CONNECTIONS) == 2 * len(system.DRIVES)
    driven = {end for _, end in system.CONNECTIONS}
    assert set(system.OPERATING_STATE[system.CART]) == \
        {n for n in system.CART_INPUTS if (system.CART, n) not in driven} == set(system.BRAKE.values())
    assert [p.name for p in system.PARTS] == [system.CART, *system.DRIVES]


def test_the_fmus_have_the_system_variables(fmu_dir):
    models = {p.model for p in system.PARTS}
    assert models == set(system.MODELS)
    var = {m: {v.name: v for v in read_model_description(str(fmu_dir / f"{m}.fmu")).modelVariables}
           for m in system.MODELS}
    cart, motor = var[system.CART_MODEL], var[system.MOTOR_MODEL]
    assert all(cart[n].causality == "input" for n in system.CART_INPUTS)
    assert all(cart[w].causality == "output" for w, _ in system.SHAFT.values())
    assert all(motor[n].causality == "input" for n in system.MOTOR_INPUTS)
    assert all(motor[n].causality == "output" for n in system.MOTOR_OUTPUTS)
    assert [n for n, v in motor.items() if v.causality == "output"] == list(system.MOTOR_OUTPUTS)


def test_the_master_columns_follow_the_system(fmu_dir):
    m = Master(scenario.load("paper_start_lifting"), {k: fmu_dir / f"{k}.fmu" for k in system.MODELS},
               system.DEFAULT_STEP, "gauss-seidel")
    try:
        cols = m.columns()
    finally:
        m.close()
    k = cols.index(system.CART_INPUTS[0])
    assert cols[k:k + len(system.CART_INPUTS)] == list(system.CART_INPUTS)
    for role in system.DRIVES:
        j = cols.index(f"{role}.w")
        assert cols[j:j + 2 + len(system.MOTOR_OUTPUTS)] == \
            [f"{role}.{n}" for n in (*system.MOTOR_INPUTS, *system.MOTOR_OUTPUTS)]
