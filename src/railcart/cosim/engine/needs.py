"""What an exchange of the master reads besides the connections: the signals of the schedule's
waiting conditions and of the override, for one state of the schedule, and their values.

Per exchange the master reads the cart's shaft speeds and each motor's M (``lean_names`` adds the
cart outputs a signal needs); a signal comes from the cart's read at t, or from what the previous
exchange set and read (the cart inputs, the motors' inputs and outputs).
"""

from __future__ import annotations

from railcart.system import CART_INPUTS, MOTOR_INPUTS, MOTOR_OUTPUTS, SHAFT


class Needs:
    """The signals an exchange of master m reads now: ``names``; ``all_signals``: every one (an
    override without declared signals); ``any``: some; where each comes from (``sig_*``), the lean
    read of the cart (``lean_names``, the shaft speeds at ``w_lean``), the motors
    whose every output is read (``motor_all``) and the first time entry due (``due``, s)."""

    def __init__(self, m):
        sched, override = m.schedule, m.override
        pending = [e.when.signal for e in sched.entries if e.when is not None and e.name not in sched.fired]
        wanted = getattr(override, "signals", None) if override is not None else None
        self.all_signals = override is not None and wanted is None
        self.any = override is not None or bool(pending)
        names = self.names = {*pending, *(wanted or ())}
        if override is not None:
            names.add("time")
        shafts = [w for w, _ in SHAFT.values()]
        lean = self.lean_names = shafts + [n for n in m.cart_outputs if n in names and n not in shafts]
        self.w_lean = [lean.index(SHAFT[role][0]) for role in m._roles]
        #: the motors first (in the order of drives()), torque sources after
        self.out_order = [*m.motors, *[r for r in m._roles if r not in m.motors]]
        # where each needed signal comes from, in the order of the full signals
        self.sig_cart = [(n, m.cart_outputs.index(n), lean.index(n)) for n in m.cart_outputs if n in names]
        self.sig_out = [(f"{r}.{k}", r, j) for r in self.out_order for j, k in enumerate(m._out_names(r))
                        if f"{r}.{k}" in names]
        self.sig_in = [(f"{r}.{k}", r, k) for r in m._roles for k in MOTOR_INPUTS if f"{r}.{k}" in names]
        self.sig_inputs = [(n, j) for j, n in enumerate(CART_INPUTS) if n in names]
        #: motors whose other outputs a signal needs: read all five (one call either way)
        self.motor_all = {role for role in m.motors
                          if self.all_signals or any(f"{role}.{n}" in names for n in MOTOR_OUTPUTS[1:])}
        self.due = sched.next_due()

    def read(self, m, cart_vals: list[float], full: bool) -> dict:
        """What the schedule and the override see at m.t: the cart outputs now (cart_vals: all of
        them if full, else those of the lean read), the inputs set and the motor outputs read at
        the previous exchange; by column name, in the order of today's signals."""
        if self.all_signals:
            out = {"time": m.t}
            out.update(zip(m.cart_outputs, cart_vals))
            for role in self.out_order:
                out.update({f"{role}.{k}": v for k, v in zip(m._out_names(role), m._out[role])})
            for role in m._roles:
                ins = {"w": m._w[role], "direction": m._direction[role], **m._in_extra.get(role, {})}
                out.update({f"{role}.{k}": v for k, v in ins.items()})
            out.update({**dict(zip(CART_INPUTS, m._inputs)), **m._cart_extra})
            return out
        out = {"time": m.t} if "time" in self.names else {}
        for name, k_full, k_lean in self.sig_cart:
            out[name] = cart_vals[k_full if full else k_lean]
        for name, role, j in self.sig_out:
            out[name] = m._out[role][j]
        for name, role, key in self.sig_in:
            extra = m._in_extra.get(role)
            if extra and key in extra:
                out[name] = extra[key]
            else:
                out[name] = (m._w if key == "w" else m._direction)[role]
        for name, j in self.sig_inputs:
            out[name] = m._inputs[j]
        return out
