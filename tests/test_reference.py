"""The monolithic reference (railcart.cosim.judge.reference) and the schedule's public API it runs on.

The reference is the judge of the co-simulation's error and the benchmarks' baseline: here it is
checked against the FMU's own stepper (railcart.physics.run.simulate, a different integration code
with the same event semantics), for conditions it locates itself against the same run replaying
them, and for the schedule's semantics (time entries, entries armed by others, replay).
"""

from __future__ import annotations

import numpy as np
import pytest

from railcart.cosim import load, loads
from railcart.cosim.judge.reference import reference
from railcart.cosim.scenarios.schedule import Schedule
from railcart.physics.cart import Inputs, ModelError
from railcart.physics.run import simulate

#: constant torques (no motor): the travel torque for 0.4 s, then the travel brake to standstill;
#: the hoist held by its brake throughout
BRAKING = """
[simulation]
stop_time = 1.5
[motors.travel]
torque = 2500.0
[[schedule]]
name = "start"
at = 0.0
travel = "forward"
hoist_brake = 20000.0
[[schedule]]
name = "brake"
at = 0.4
travel = "off"
travel_brake = 3000.0
"""

#: a condition on the rope, and an entry armed only once it fired
LIFT_AND_STOP = """
[simulation]
stop_time = 2.0
[motors.travel]
preset = "travel_linear_soft"
[motors.hoist]
preset = "hoist_linear"
M_start = 142.2
[[schedule]]
name = "start"
at = 0.0
travel = "forward"
hoist = "lift"
[[schedule]]
name = "hoist stop"
when = "rope_length <= 5.99"
hoist = "off"
hoist_brake = 20000.0
[[schedule]]
name = "travel off"
when = "time >= 0.0"
after = "hoist stop"
travel = "off"
"""


# ---- the schedule's public API ------------------------------------------------------------------
def test_fire_an_armed_entry_at_a_time_found_outside():
    sc = loads(LIFT_AND_STOP)
    s = Schedule(sc.schedule)
    assert [e.name for e in s.update(0.0, None)] == ["start"]
    assert [e.name for e in s.armed()] == ["hoist stop"]  # "travel off" waits for it
    ev = s.fire("hoist stop", 0.123)
    assert (ev.time, ev.name) == (0.123, "hoist stop") and s.fired["hoist stop"] == 0.123
    assert s.settings.hoist == 0 and s.settings.hoist_brake == 20000.0
    assert [e.name for e in s.armed()] == ["travel off"]  # armed now, fires at the next update
    assert [e.name for e in s.update(0.123, {"time": 0.123})] == ["travel off"]
    assert s.settings.travel == 0
    assert [e.name for e in s.events] == ["start", "hoist stop", "travel off"]


def test_fire_refuses_an_entry_that_is_not_armed():
    s = Schedule(loads(LIFT_AND_STOP).schedule)
    with pytest.raises(ValueError, match="'travel off' is not armed: 'hoist stop' has not fired"):
        s.fire("travel off", 0.1)
    s.update(0.0, None)
    with pytest.raises(ValueError, match="'start' is not armed: fired already"):
        s.fire("start", 0.1)
    with pytest.raises(KeyError, match="no schedule entry 'nope'"):
        s.fire("nope", 0.1)
    assert s.fired == {"start": 0.0}  # nothing fired by the refusals


# ---- the reference -----------------------------------------------------------------------------------
@pytest.mark.slow  # the scipy path, seconds
def test_reference_agrees_with_the_fmus_stepper_through_stick_slip():
    """Time entries only, constant torques: the reference (one LSODA/Radau integration across the
    output points) and simulate() (RailCart.fmu's Radau stepper restarted every step, the inputs a
    function of t) through the cart's breakaway and the brake sticking."""
    sc = loads(BRAKING)
    ref = reference(sc, 0.01, method="Radau")  # rtol 1e-6, as RailCart.fmu

    def u(t, y):
        return Inputs(2500.0 if t < 0.4 else 0.0, 0.0, 0.0 if t < 0.4 else 3000.0, 20000.0)

    sim = simulate(1.5, 0.01, u, values=sc.cart_values(), rtol=1e-6)
    assert np.allclose(ref.time, sim["time"], atol=1e-12)
    for name in ("v_cart", "dq[1]", "M_coupling", "swing_deg", "q[4]"):  # measured: 1e-5 at most
        span = np.ptp(sim[name])
        assert np.max(np.abs(ref[name] - sim[name])) <= 1e-4 * span, name
    assert any("7 friction transitions" in n for n in ref.notes), ref.notes  # breakaway, sticking ...
    # the brake sticks and holds at the end in both, the cart has not come back
    assert ref["brake_holding"][-1] == sim["brake_holding"][-1] == 1.0
    assert ref["M1st"][-1] == 3000.0 and ref["M1"][-1] == 0.0
    assert [(e.name, e.time) for e in ref.events] == [("start", 0.0), ("brake", 0.4)]


@pytest.mark.slow  # the scipy path, seconds
def test_reference_locates_a_condition_and_replaying_it_gives_the_same_run():
    sc = loads(LIFT_AND_STOP)
    located = reference(sc, 0.01, rtol=1e-9, method="LSODA")
    times = located.event_times()
    t_stop = times["hoist stop"]
    assert 0.0 < t_stop < 2.0 and times["travel off"] == t_stop
    # the rope length crosses 5.99 m exactly there: above before, below after (the grid rows)
    before, after = located.time <= t_stop, located.time > t_stop
    assert np.all(located["rope_length"][before] > 5.99) and located["rope_length"][after][0] <= 5.99 + 1e-6
    assert np.all(located["M2st"][after] == 20000.0) and np.all(located["M2st"][before] == 0.0)
    assert np.all(located["M1"][after] == 0.0)  # travel off, armed by the hoist stop
    replayed = reference(sc, 0.01, rtol=1e-9, method="LSODA", events=times)
    assert replayed.event_times() == times
    for name in ("v_cart", "rope_length", "M_coupling"):
        assert np.max(np.abs(located[name] - replayed[name])) <= 1e-6 * np.ptp(located[name]), name


def test_replayed_times_win_over_conditions_and_missing_ones_are_noted():
    sc = loads(LIFT_AND_STOP)
    ref = reference(sc, 0.01, events={"start": 0.0, "hoist stop": 0.5})
    assert ref.event_times() == {"start": 0.0, "hoist stop": 0.5}  # not where the rope reached 5.99 m
    assert any("never fired in the run compared with: travel off" in n for n in ref.notes)
    assert ref["M2st"][ref.time > 0.5][0] == 20000.0 and ref["M2st"][ref.time < 0.5 - 1e-9][-1] == 0.0
    # the row at the switch shows the inputs after it (as the master's row there)
    assert ref["M2st"][np.isclose(ref.time, 0.5)][0] == 20000.0


def test_reference_names_the_scenario_when_the_model_stops():
    sc = load("paper_start_lifting")
    short_rope = sc.replace(schedule=sc.schedule[:1], stop_time=5.0, cart={**sc.cart, "L": 1.05})
    with pytest.raises(ModelError, match="monolithic reference of paper_start_lifting: rope length "
                                         "reached l_min = 1 m at t = 1"):
        reference(short_rope, 0.1)  # lifts at about 0.05 m/s: 5 cm in about 1 s
