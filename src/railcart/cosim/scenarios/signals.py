"""The cart system's signals by name: their units and descriptions (RailCart.fmu's outputs and
inputs from railcart.physics, the motors' from MotorCharacteristic.fmu's VARIABLES), for the
scenario's conditions and the result files' titles."""

from __future__ import annotations


def known_units(motors: bool = False) -> dict[str, str]:
    """Units of the cart's signals by name (RailCart.fmu's outputs and inputs, from railcart.physics);
    motors: also the motors' (``travel.M``, ``hoist.n_motor``: MotorCharacteristic.fmu's interface)."""
    from railcart.physics import cart as cart_model
    from railcart.physics.parameters import START_BOUNDS
    from railcart.system import CART_INPUTS

    units = {"time": "s", **{k: v[2] for k, v in START_BOUNDS.items()},
             **{name: unit for name, unit, _ in cart_model.OUTPUTS}}
    units.update({name: "N.m" for name in CART_INPUTS})
    if motors:
        units.update({name: unit for name, (unit, _) in _motor_interface().items()})
    return units


_MOTOR: dict[str, tuple[str, str]] = {}


def _motor_interface() -> dict[str, tuple[str, str]]:
    """``travel.NAME``/``hoist.NAME`` -> (unit, description) of MotorCharacteristic.fmu's inputs
    and outputs, from its VARIABLES (the interface's one home); empty where it cannot be read."""
    if not _MOTOR:
        try:
            from railcart import paths
            from railcart.docgen import model_class

            cls = model_class(paths.fmu_src().parent, "MotorCharacteristic")
            for v in cls.VARIABLES:
                if v.causality in ("input", "output"):
                    for role in ("travel", "hoist"):
                        _MOTOR[f"{role}.{v.name}"] = (v.unit or ("1" if v.type == "Real" else ""),
                                                      v.description or "")
        except Exception:  # noqa: BLE001 - units are a help here, never a reason to fail a read
            return {}
    return _MOTOR


def known_descriptions() -> dict[str, str]:
    """Descriptions of the cart's signals by name (RailCart.fmu's outputs, from railcart.physics)."""
    from railcart.physics import cart as cart_model

    out = {name: text for name, (_, text) in _motor_interface().items()}
    out.update({name: text for name, _, text in cart_model.OUTPUTS})
    return out
