"""The cart system: its parts, their wiring, the operating state and the default step, in one place.

    cart.dq[1] -> travel.w,  travel.M -> cart.M1      (travel drive, slow-speed shaft)
    cart.dq[5] -> hoist.w,   hoist.M  -> cart.M2      (hoist drive, drum)
    the schedule -> travel.direction, hoist.direction, cart.M1st, cart.M2st

The co-simulation master (``railcart.cosim``), the SSP/OSP export (``railcart.fmi.ssp``) and the
benchmarks read these names from here. Imports only ``railcart.physics``, so every layer above may
import it. Torques in N.m reduced to the driven shaft, speeds in rad/s, as in the FMUs.
"""

from __future__ import annotations

from dataclasses import dataclass

from railcart.physics import motor
from railcart.physics.cart import Inputs

#: FMU model names (= model identifiers, the file stems of the built FMUs)
CART_MODEL = "RailCart"
MOTOR_MODEL = "MotorCharacteristic"
MODELS = (CART_MODEL, MOTOR_MODEL)

#: the drives of the cart, in the order of the master's columns
DRIVES = ("travel", "hoist")
#: RailCart.fmu inputs (N.m): travel torque at the slow-speed shaft, hoist torque at the drum,
#: travel brake moment, hoist brake moment (M1, M2, M1st, M2st: the fields of cart.Inputs)
CART_INPUTS = Inputs._fields
#: MotorCharacteristic.fmu inputs: shaft speed w (rad/s), contactor state direction (+1, 0, -1)
MOTOR_INPUTS = ("w", "direction")
#: MotorCharacteristic.fmu outputs: M (N.m at the shaft), M_motor (N.m), n_motor (rpm), slip (1), P (W)
MOTOR_OUTPUTS = motor.DriveOutput._fields
#: per drive: (cart output feeding the motor's w, cart input taking the motor's M: M1, M2)
SHAFT = dict(zip(DRIVES, zip(("dq[1]", "dq[5]"), CART_INPUTS[:2])))
#: per drive: the cart input of its brake moment (set by the schedule): M1st, M2st
BRAKE = dict(zip(DRIVES, CART_INPUTS[2:]))

#: communication step (s) of the master and of the exported system; why 1 ms: railcart.cosim.engine.master
DEFAULT_STEP = 1e-3


def step_of(step: float | None, scenario) -> float:
    """The communication step (s) of a run: step if given, else the scenario's ``step``, else
    DEFAULT_STEP."""
    return float(step if step is not None else scenario.step or DEFAULT_STEP)


@dataclass(frozen=True)
class Part:
    """A component of the cart system: an instance of one of the project's FMUs."""

    name: str  # instance name in the system
    model: str  # FMU model name
    description: str
    preset: str | None = None  # motor preset (railcart.physics.motor.PRESETS)


CART = "cart"  # the cart's instance name
PARTS = (
    Part(CART, CART_MODEL, "rail-guided cart with the rope-suspended payload (6-DOF)"),
    Part("travel", MOTOR_MODEL, "travel drive: cage motor by Kloss, i = 75", "travel_kloss"),
    Part("hoist", MOTOR_MODEL, "hoist drive: crane-duty cage motor by Kloss, i = 150", "hoist_kloss"),
)
#: (start element, start connector) -> (end element, end connector), per drive: speed, then torque
CONNECTIONS = tuple(c for role in DRIVES for c in (
    ((CART, SHAFT[role][0]), (role, "w")),
    ((role, "M"), (CART, SHAFT[role][1])),
))
#: start values of the inputs no connection drives: motors on (forward, lifting), brakes released
OPERATING_STATE = {
    CART: {BRAKE[role]: 0.0 for role in DRIVES},
    **{role: {"direction": 1} for role in DRIVES},
}
