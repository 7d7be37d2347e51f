"""railcart.system, the one definition of the cart system, against what still keeps its own copy
(railcart.cosim.scenario, railcart.fmi.ssp, until they import it) and against the FMUs."""

from __future__ import annotations

from fmpy import read_model_description

from railcart import system
from railcart.cosim import scenario
from railcart.cosim.master import SHAFT, Master
from railcart.cosim.result import INPUT_COLUMNS
from railcart.fmi import ssp


def test_the_copies_agree_with_the_system():
    assert (scenario.DRIVES, scenario.CART_INPUTS, scenario.MOTOR_INPUTS, tuple(scenario.MOTOR_OUTPUTS)) == \
        (system.DRIVES, system.CART_INPUTS, system.MOTOR_INPUTS, tuple(system.MOTOR_OUTPUTS))
    assert ssp.MODELS == system.MODELS and ssp.STEP == system.DEFAULT_STEP
    assert ssp.CONNECTIONS == system.CONNECTIONS and ssp.OPERATING_STATE == system.OPERATING_STATE
    assert [(p.name, p.model, p.description, p.preset) for p in ssp.PARTS] == \
        [(p.name, p.model, p.description, p.preset) for p in system.PARTS]
    assert SHAFT is system.SHAFT and INPUT_COLUMNS == ("time", *system.CART_INPUTS)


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
