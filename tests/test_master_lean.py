"""The lean master computes what the master before it computed: same rows, bit for bit.

``OldMaster``/``old_run`` (tests/old_master.py) are the master as it was before the lean one
(commit 9659a20: every output read at every exchange through fmpy's per-call wrappers, every
exchange made into a row); each case runs both on the same FMUs and compares the tables exactly
(NaN equal to NaN), the events, status, message, step count and the FMU log. Every test runs
twice: with the plain stretches in C (RAILCART_STREAM=c, railcart.cosim.engine.cstream) and in Python
(RAILCART_STREAM=python, railcart.cosim.engine.program.Interpreter): the same step programs.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from fmpy import read_model_description
from old_master import old_run

from railcart.cosim import load, loads, run
from railcart.cosim.engine import cstream, program
from railcart.cosim.engine import fmus as fmus_module
from railcart.cosim.scenarios.scenario import Action, Condition, Entry


# ---- the two streams ---------------------------------------------------------------------------------
@pytest.fixture(autouse=True, params=["c", pytest.param("python", marks=pytest.mark.slow)])
def stream(request, monkeypatch):
    """Every test of this file with the stretches in C and in Python (the stream the master uses)."""
    monkeypatch.setenv("RAILCART_STREAM", request.param)
    if request.param == "c" and cstream.load() is None:
        pytest.fail(f"{cstream.unavailable_reason()}: the C stream needs a C compiler (apt-get install gcc)")
    return request.param


@pytest.fixture
def reasons(monkeypatch):
    """Why each call of the C loop returned (program.REASONS' names), in order, over a test's runs."""
    seen = []
    real = cstream.Runner.run

    def spy(self, *a, **k):
        reason = real(self, *a, **k)
        seen.append(program.REASONS[reason])
        return reason
    monkeypatch.setattr(cstream.Runner, "run", spy)
    return seen


# ---- the comparison ------------------------------------------------------------------------------
def assert_same(res, old: dict) -> None:
    """run()'s Result against old_run()'s record: bit-identical."""
    assert res.names == old["names"]
    assert len(res) == len(old["data"]["time"])
    for name in res.names:
        a, b = res[name], old["data"][name]
        same = np.array_equal(a.view(np.int64), b.view(np.int64))  # the bits (NaN payloads too)
        assert same, (name, np.flatnonzero(a != b)[:5], a[a != b][:3], b[a != b][:3])
    assert res.events == old["events"]
    assert (res.status, res.message, res.steps) == (old["status"], old["message"], old["steps"])
    assert res.log == old["log"]


def early_events(sc):
    """full_cycle with conditions that fire within 2 s (on cart outputs and on motor outputs, one
    armed by another) and a time entry off the step grid."""
    return sc.replace(schedule=(
        sc.schedule[0],
        Entry("hoist stop", Action(hoist=0, hoist_brake=20000.0), when=Condition("rope_length", "<=", 5.98)),
        Entry("travel stop", Action(travel=0, travel_brake=3000.0), when=Condition("q[4]", ">=", 0.3)),
        Entry("restart", Action(travel=1, travel_brake=0.0), when=Condition("travel.slip", "<", 0.5),
              after="travel stop"),
        Entry("drag", Action(travel_brake=100.0), when=Condition("travel.n_motor", ">=", 1000.0)),
        Entry("lift again", Action(hoist=1, hoist_brake=0.0), at=1.2345)))


INTERVALS = {"every step": None, "1 ms": 1e-3, "10 ms": 1e-2}


def _matrix(axes: dict, fast: set) -> list:
    """Every combination of the axes' values as pytest params (ids joined by '-'); the
    combinations not in fast are marked slow: the fast loop runs a diagonal, the full suite all."""
    import itertools

    out = []
    for combo in itertools.product(*axes.values()):
        marks = () if combo in fast else (pytest.mark.slow,)
        out.append(pytest.param(*combo, marks=marks, id="-".join(combo)))
    return out


@pytest.mark.parametrize("name, algorithm, interval", _matrix(
    {"name": ["paper_start_lifting", "full_cycle", "full_cycle, early events"],
     "algorithm": ["gauss-seidel", "jacobi"], "interval": list(INTERVALS)},
    fast={("paper_start_lifting", "gauss-seidel", "every step"), ("full_cycle", "jacobi", "10 ms"),
          ("full_cycle, early events", "gauss-seidel", "10 ms")}))
def test_same_rows_as_the_old_master(fmu_dir, streamed, stream, name, algorithm, interval):
    sc = load(name.split(",")[0])
    if "events" in name:
        sc = early_events(sc)
    sc = sc.replace(output_interval=INTERVALS[interval])
    kw = dict(algorithm=algorithm, stop_time=2.0, fmu_dir=fmu_dir)
    res = run(sc, progress=False, build=False, **kw)
    old = old_run(sc, **kw)
    assert res.ok, res.message
    assert_same(res, old)
    assert in_c(streamed, stream) and streamed[0] > 0.9 * res.steps
    n_grid = 2000 // (10 if interval == "10 ms" else 1) + 1
    if "events" in name:
        assert [e.name for e in res.events] == ["start", "hoist stop", "drag", "travel stop", "restart",
                                                "lift again"], res.events
        assert len(res) > n_grid  # the events off the recording grid are rows too
    else:
        assert len(res) == n_grid


def _poison_cart(t, s):
    return {"M1": math.nan} if t >= 0.1045 else None


def _poison_hoist(t, s):
    return {"hoist.w": math.nan} if t >= 0.1045 else None


def _disturb(t, s):
    """Reads signals of the previous exchange (a motor output, an input) and overrides a motor
    input and a cart input."""
    if t <= 0.2:
        return None
    return {"travel.w": s["dq[1]"] * 0.5, "M2st": 100.0 if s["hoist.slip"] > 0 else 0.0,
            "M1": s["M1"] * 0.9 + s["travel.M"] * 0.1}


@pytest.mark.parametrize("interval", ["every step", "10 ms"])
@pytest.mark.parametrize("algorithm", ["gauss-seidel", "jacobi"])
@pytest.mark.parametrize("override", [_poison_cart, _poison_hoist, _disturb],
                         ids=["cart fails", "motor fails", "disturbance"])
def test_same_rows_with_overrides_and_failures(fmu_dir, override, algorithm, interval):
    """A failure between recording points (t = 0.105 s) still ends the table with the row of the
    failing step's start, equal to the old one."""
    sc = load("paper_start_lifting").replace(output_interval=INTERVALS[interval])
    kw = dict(algorithm=algorithm, stop_time=0.3, fmu_dir=fmu_dir, override=override)
    res = run(sc, progress=False, build=False, **kw)
    old = old_run(sc, **kw)
    assert_same(res, old)
    if override is _disturb:
        assert res.ok
        assert np.any(res["travel.w"] != res["dq[1]"])  # the override did act
    else:
        assert res.status == "failed" and res.t_end == pytest.approx(0.105)
        assert np.all(np.isfinite(res["q[4]"])) and len(res) == (106 if interval == "every step" else 12)


# ---- reading only what is needed -------------------------------------------------------------------
@pytest.fixture
def counted_reads(monkeypatch):
    """Every fmi2Get* call from here on, as (instance address, function, number of values)."""
    calls = []
    raw = dict(fmus_module._RAW)

    def counting(name, proto):
        def make(spec):
            fn = proto(spec)
            if not name.startswith("fmi2Get"):
                return fn

            def call(comp, vrs, n, vals):
                calls.append((comp, name, n))
                return fn(comp, vrs, n, vals)
            return call
        return make
    monkeypatch.setattr(fmus_module, "_RAW", {name: counting(name, proto) for name, proto in raw.items()})
    return calls


def test_reads_per_step_only_what_the_connections_need(fmu_dir, counted_reads, streamed, stream):
    """10 ms output interval, 1 ms step, no condition waiting after the start (paper case with the
    hoist stop fired early): between recording points the cart gives 2 values (dq[1], dq[5]) and
    each motor 1 (M) per step; all outputs are read at the recording points only."""
    sc = load("paper_start_lifting")
    sc = sc.replace(output_interval=0.01, schedule=(
        sc.schedule[0], Entry("hoist stop", Action(hoist=0, hoist_brake=20000.0),
                              when=Condition("time", ">=", 0.0555))))
    from railcart.cosim.engine.master import Master

    seen = {}
    real_init = Master.__init__

    def spy_init(self, *a, **k):
        real_init(self, *a, **k)
        seen["cart"] = self.cart.component
        seen.update({role: m.component for role, m in self.motors.items()})
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(Master, "__init__", spy_init)
        res = run(sc, stop_time=0.1, fmu_dir=fmu_dir, progress=False, build=False)
    assert res.ok and [e.name for e in res.events] == ["start", "hoist stop"]
    assert res.steps == 100 and len(res) == 12  # 0, 0.01, ..., 0.1 and the event at 0.056
    assert in_c(streamed, stream) and streamed[0] > 90  # (the C stream calls the counting functions)
    md = read_model_description(str(fmu_dir / "RailCart.fmu"))
    types = [v.type for v in md.modelVariables if v.causality == "output"]
    n_real, n_bool = types.count("Real"), types.count("Boolean")
    assert (n_real, n_bool) == (33, 3)
    cart = [(f, n) for c, f, n in counted_reads if c == seen["cart"]]
    travel = [(f, n) for c, f, n in counted_reads if c == seen["travel"]]
    # all outputs at the 11 recording points and at the event (read again once it fired) only
    assert cart.count(("fmi2GetReal", n_real)) == cart.count(("fmi2GetBoolean", n_bool)) == 12
    # at the other 90 exchanges dq[1], dq[5] ("time" of the waiting condition needs no read)
    assert cart.count(("fmi2GetReal", 2)) == 90 and len(cart) == 2 * 12 + 90
    # motors: M alone per exchange, all five at initialization and at the 12 recorded points
    assert travel.count(("fmi2GetReal", 5)) == 1 + 12
    assert travel.count(("fmi2GetReal", 1)) == 101 - 12 and len(travel) == 102


def test_condition_and_declared_override_signals_are_read(fmu_dir, counted_reads):
    """A waiting condition on a cart output adds it to the per-step read; an override naming its
    signals sees those (equal to what the old master passed) and no others."""
    sc = load("paper_start_lifting").replace(output_interval=0.05)
    seen_new, seen_old = [], []

    def watch(t, signals):
        seen_new.append(dict(signals))
    watch.signals = ("v_cart", "hoist.slip", "M2", "travel.direction")
    res = run(sc, stop_time=0.1, fmu_dir=fmu_dir, progress=False, build=False, override=watch)
    old_run(sc, stop_time=0.1, fmu_dir=fmu_dir, override=lambda t, s: seen_old.append(dict(s)))
    assert res.ok and len(seen_new) == len(seen_old) == 101
    for new, old in zip(seen_new, seen_old):
        assert set(new) == {"time", "rope_length", *watch.signals}  # rope_length: the hoist stop waits
        assert new == {k: old[k] for k in new}
    # per exchange the cart gave dq[1], dq[5], v_cart, rope_length (4 values) between recordings
    assert len(res) == 3  # 0, 0.05, 0.1
    assert sum(1 for c, f, n in counted_reads if f == "fmi2GetReal" and n == 4) == 101 - 3
    bad = lambda t, s: None  # noqa: E731
    bad.signals = ("v_kart",)
    with pytest.raises(ValueError, match="no signal .v_kart."):
        run(sc, stop_time=0.01, fmu_dir=fmu_dir, progress=False, build=False, override=bad)


# ---- the stream (Master.stream): run()'s tight loop between the exchanges that need the general path ----
@pytest.fixture
def streamed(monkeypatch, stream):
    """[communication steps done by Master.stream, of them in C], summed over the runs of a test;
    checks that the Python stream made none in C."""
    from railcart.cosim.engine.master import Master

    count = [0, 0]
    real = Master.stream

    def spy(self, *a, **k):
        before, before_c = self.steps, self.c_steps
        try:
            return real(self, *a, **k)
        finally:
            count[0] += self.steps - before
            count[1] += self.c_steps - before_c
    monkeypatch.setattr(Master, "stream", spy)
    yield count
    if stream == "python":
        assert count[1] == 0


def in_c(streamed, stream) -> bool:
    """Whether every streamed step went through the C loop on the C stream (none on the Python one)."""
    return streamed[1] == (streamed[0] if stream == "c" else 0)


def many_sources(sc):
    """full_cycle with conditions on every kind of signal the stream evaluates itself: a Boolean cart
    output, a cart input set by the master (M2) and by the schedule (M1st), a motor output other
    than M, a motor input (direction), the time; entries armed by others; entries never armed whose
    times still shorten a step (one within TIME_EPS after a grid point, which shortens none); a
    time entry within TIME_EPS after a grid point."""
    return sc.replace(schedule=(
        sc.schedule[0],
        Entry("moving", Action(travel_brake=1.0), when=Condition("cart_standstill", "<", 0.5)),
        Entry("M2 high", Action(travel_brake=2.0), when=Condition("M2", ">=", 30000.0)),
        Entry("lifted", Action(hoist=0, hoist_brake=20000.0), when=Condition("hoist.M_motor", "<=", 72.0)),
        Entry("hoist off", Action(travel_brake=3.0), when=Condition("hoist.direction", "<", 1),
              after="lifted"),
        Entry("braked", Action(travel_brake=0.0), when=Condition("M1st", ">=", 2.5), after="hoist off"),
        Entry("never", Action(travel=0), when=Condition("q[4]", ">=", 1e6)),
        Entry("orphan", Action(travel=-1), at=0.5005, after="never"),
        Entry("orphan at a grid point", Action(travel=-1), at=0.6 + 1e-10, after="never"),
        Entry("late orphan", Action(travel=-1), at=0.6505, after="never"),
        Entry("near grid", Action(travel_brake=5.0), at=0.7 + 1e-10),
        Entry("late", Action(travel_brake=6.0), when=Condition("time", ">=", 1.2345))))


TORQUE_HOIST = """
[simulation]
stop_time = 1.0
[motors.travel]
preset = "travel_kloss"
[motors.hoist]
torque = 9900.0
[[schedule]]
name = "start"
at = 0.0
travel = "forward"
hoist = "lift"
[[schedule]]
name = "stop"
when = "q[4] >= 0.05"
travel = "off"
hoist = "off"
hoist_brake = 20000.0
"""


def rope_runs_out(sc):
    """paper_start_lifting lowering from 11.9 m: the cart returns fmi2Discard at l_max = 12 m in the
    step from 0.836 s (Gauss-Seidel; Jacobi 0.835 s), inside a stretch of the stream (between
    recording points at 10 ms)."""
    return sc.replace(cart={**sc.cart, "L": 11.9},
                      schedule=(Entry("start", Action(travel=1, hoist=-1), at=0.0),))


def w_waits(sc):
    """A condition on a motor's w (the previous exchange's, which the stream does not keep) armed
    by an entry firing at the same exchange: the general exchange runs while it waits."""
    return sc.replace(schedule=(
        sc.schedule[0],
        Entry("moved", Action(travel_brake=1.0), when=Condition("q[4]", ">=", 0.001)),
        Entry("turning", Action(travel_brake=2.0), when=Condition("travel.w", ">", -1e3), after="moved")))


@pytest.mark.parametrize("case, algorithm, interval", _matrix(
    {"case": ["many sources", "torque source", "rope runs out", "w waits"],
     "algorithm": ["gauss-seidel", "jacobi"], "interval": ["every step", "10 ms"]},
    fast={("many sources", "gauss-seidel", "every step"), ("torque source", "jacobi", "10 ms"),
          ("rope runs out", "gauss-seidel", "10 ms"), ("w waits", "jacobi", "every step")}))
def test_the_stream_gives_the_old_rows(fmu_dir, streamed, stream, case, algorithm, interval):
    if case == "w waits":
        sc = w_waits(load("paper_start_lifting")).replace(output_interval=INTERVALS[interval])
        kw = dict(algorithm=algorithm, stop_time=0.3, fmu_dir=fmu_dir)
        res = run(sc, progress=False, build=False, **kw)
        assert_same(res, old_run(sc, **kw))
        moved, turning = res.events[1:]
        assert (moved.name, turning.name) == ("moved", "turning") and moved.time == turning.time
        assert 0 < streamed[0] <= round((0.3 - moved.time) / 1e-3)  # from the firing on
        assert in_c(streamed, stream)
        return
    if case == "many sources":
        sc, stop = many_sources(load("full_cycle")), 2.0
    elif case == "torque source":
        sc, stop = loads(TORQUE_HOIST, "torque.toml"), 0.9996  # a last step of 0.6 ms
    else:
        sc, stop = rope_runs_out(load("paper_start_lifting")), 2.0
    sc = sc.replace(output_interval=INTERVALS[interval])
    kw = dict(algorithm=algorithm, stop_time=stop, fmu_dir=fmu_dir)
    res = run(sc, progress=False, build=False, **kw)
    assert_same(res, old_run(sc, **kw))
    assert streamed[0] > 0.9 * res.steps  # nearly every step went through the stream
    assert in_c(streamed, stream)
    if case == "many sources":
        assert res.ok and {e.name for e in res.events} == {
            "start", "moving", "M2 high", "lifted", "hoist off", "braked", "near grid", "late"}
        assert res.steps == 2002  # two steps split at the never armed entries' times
    elif case == "torque source":
        assert res.ok and [e.name for e in res.events] == ["start", "stop"] and res.steps == 1000
        assert res.t_end == stop
        assert np.all(res["hoist.M"][res.time < 0.418 - 1e-9] == 9900.0) and res["hoist.M"][-1] == 0.0
    else:
        assert res.status == "failed" and "rope length reached l_max" in res.message
        t_fail = 0.836 if algorithm == "gauss-seidel" else 0.835
        assert res.message.startswith(f"cart: fmi2DoStep at t = {t_fail:g} s")
        assert res.t_end == pytest.approx(t_fail) and np.all(np.isfinite(res["q[4]"]))


def test_the_row_buffer_grows_in_the_stream(fmu_dir, streamed, stream, reasons, monkeypatch):
    """A buffer of 1 row, doubled whenever it is full (also between two rows of one stretch; the C
    loop returns for it before the step that records)."""
    from railcart.cosim.results import recorder
    from railcart.cosim.results.recorder import Rows

    monkeypatch.setattr(recorder, "Rows", lambda n_cols, capacity=1: Rows(n_cols, 1))
    sc = many_sources(load("full_cycle")).replace(output_interval=0.01)
    kw = dict(stop_time=0.3, fmu_dir=fmu_dir)
    res = run(sc, progress=False, build=False, **kw)
    assert_same(res, old_run(sc, **kw))
    assert len(res) == 31 + 5 and streamed[0] > 0.9 * res.steps  # the grid and 5 events off it
    assert in_c(streamed, stream) and ("full" in reasons) == (stream == "c")


class Quiet:
    """An override that changes nothing and reads no signal (a clock, a probe)."""

    signals = ()

    def __init__(self):
        self.calls = 0

    def __call__(self, t, signals):
        self.calls += 1


def _watch(seen):
    def watch(t, signals):
        seen.append(dict(signals))
    watch.signals = ("v_cart", "hoist.slip", "M2", "travel.direction", "cart_standstill", "hoist.M")
    return watch


def _sparse(t, s):
    """Overrides a motor input and a cart input in two short windows only."""
    if 0.1 <= t < 0.103 or abs(t - 0.2) < 1e-9:
        return {"travel.w": s["dq[1]"] * 0.5, "M1": s["M1"] * 0.9 + s["travel.M"] * 0.1}
    return None


_sparse.signals = ("dq[1]", "M1", "travel.M")


def _poison_declared(t, s):
    return {"M1": math.nan} if t >= 0.1045 else {}


_poison_declared.signals = ()


@pytest.mark.parametrize("interval", ["every step", "10 ms"])
@pytest.mark.parametrize("algorithm", ["gauss-seidel", "jacobi"])
@pytest.mark.parametrize("kind", ["quiet", "watch", "sparse", "poison"])
def test_overrides_with_declared_signals_in_the_stream(fmu_dir, streamed, kind, algorithm, interval):
    """An override naming its signals is called by the stream with those signals (equal to what the
    old master passed); values it returns are set as exchange() sets them, failures included."""
    sc = load("paper_start_lifting").replace(output_interval=INTERVALS[interval])
    seen_new, seen_old = [], []
    override = {"quiet": Quiet(), "watch": _watch(seen_new), "sparse": _sparse,
                "poison": _poison_declared}[kind]
    old_override = (lambda t, s: seen_old.append(dict(s))) if kind == "watch" else \
        (lambda t, s: None) if kind == "quiet" else override
    kw = dict(algorithm=algorithm, stop_time=0.3, fmu_dir=fmu_dir)
    res = run(sc, progress=False, build=False, override=override, **kw)
    assert_same(res, old_run(sc, override=old_override, **kw))
    assert streamed[0] > 0.9 * res.steps and streamed[1] == 0  # an override is called from Python
    if kind == "quiet":
        assert res.ok and override.calls == 301
    elif kind == "watch":
        assert len(seen_new) == len(seen_old) == 301
        for new, old in zip(seen_new, seen_old):
            assert set(new) == {"time", "rope_length", *_watch(None).signals}
            assert new == {k: old[k] for k in new}
            assert [type(new[k]) for k in new] == [type(old[k]) for k in new]
    elif kind == "sparse":
        assert res.ok and np.any(res["travel.w"] != res["dq[1]"])
    else:
        assert res.status == "failed" and res.t_end == pytest.approx(0.105)


# ---- the C stream: where it returns to Python -------------------------------------------------------
def assert_same_results(a, b) -> None:
    """Two Results of run(): bit-identical tables, the same events, status, message, steps and log."""
    assert a.names == b.names and len(a) == len(b)
    for name in a.names:
        assert np.array_equal(a[name].view(np.int64), b[name].view(np.int64)), name
    assert a.events == b.events
    assert (a.status, a.message, a.steps, a.log) == (b.status, b.message, b.steps, b.log)


def test_conditions_fire_inside_c_stretches(fmu_dir, streamed, stream, reasons):
    """The conditions of early_events (on cart outputs and motor outputs, one armed by another) come
    true inside stretches of the C loop: it returns after the read of that exchange ("hit") and
    Python makes it; with a progress bar the loop also returns every PROGRESS_EVERY steps. The rows
    are the old master's."""
    sc = early_events(load("full_cycle")).replace(output_interval=0.01)
    kw = dict(stop_time=2.0, fmu_dir=fmu_dir)
    res = run(sc, progress=True, build=False, **kw)
    assert res.ok and in_c(streamed, stream)
    assert_same(res, old_run(sc, **kw))
    when = {e.time for e in res.events if e.name in ("hoist stop", "drag", "travel stop", "restart")}
    if stream == "c":
        assert reasons.count("hit") == len(when) == 3  # (travel stop arms restart: both at once)
        assert reasons.count("chunk") >= 2 and reasons[-1] == "stop"
    else:
        assert reasons == []


@pytest.mark.parametrize("interval", ["every step", "10 ms"])
def test_a_cart_discard_inside_a_c_stretch(fmu_dir, streamed, stream, reasons, interval):
    """RailCart's fmi2Discard at l_max in the step from 0.836 s: the C loop returns the failed doStep,
    Python raises it with the cart's message and ends the table with the row of the step's start
    (read after the failure when that exchange did not record), as the old master."""
    sc = rope_runs_out(load("paper_start_lifting")).replace(output_interval=INTERVALS[interval])
    kw = dict(stop_time=2.0, fmu_dir=fmu_dir)
    res = run(sc, progress=False, build=False, **kw)
    assert_same(res, old_run(sc, **kw))
    assert res.status == "failed"
    assert res.message.startswith("cart: fmi2DoStep at t = 0.836 s returned discard")
    assert res.t_end == pytest.approx(0.836) and in_c(streamed, stream)
    assert reasons[-1:] == (["fail"] if stream == "c" else [])


@pytest.mark.parametrize("interval", ["every step", "10 ms"])
def test_a_motor_error_inside_a_c_stretch(fmu_dir, monkeypatch, streamed, stream, reasons, interval):
    """The travel motor gets w = NaN in its 150th fmi2SetReal of w (t = 0.148 s, inside a stretch): the
    set warns and the run goes on, the motor's fmi2DoStep fails. The C stream reports what the Python
    stream reports: the same message (the doStep's alone, not the warning of the set before it: the
    log count the C loop keeps), log, rows, the row of the failed step's start."""
    from ctypes import addressof, c_double

    raw = dict(fmus_module._RAW)
    sets: dict[int, int] = {}
    nan = (c_double * 1)(math.nan)

    def make_set(spec):
        fn = raw["fmi2SetReal"](spec)

        def set_real(comp, vrs, n, vals):  # the first instance to get its 150th set of one value
            if n == 1:
                sets[comp] = sets.get(comp, 0) + 1
                if sets[comp] == 150 and sum(v >= 150 for v in sets.values()) == 1:
                    return fn(comp, vrs, n, addressof(nan))
            return fn(comp, vrs, n, vals)
        return set_real
    monkeypatch.setattr(fmus_module, "_RAW", {**raw, "fmi2SetReal": make_set})
    sc = load("paper_start_lifting").replace(output_interval=INTERVALS[interval])
    kw = dict(stop_time=0.3, fmu_dir=fmu_dir, progress=False, build=False)
    res = run(sc, **kw)
    c_steps, c_reasons = streamed[1], list(reasons)
    sets.clear()
    ref = run(sc, stream="python", **kw)
    assert_same_results(res, ref)
    assert res.status == "failed" and res.message == (
        "travel: fmi2DoStep at t = 0.148 s returned error: fmi2DoStep: non-finite input: w = nan")
    warned = [r for r in res.log if r.instance == "travel" and r.status == 1]
    assert len(warned) == 1 and "input w = nan rad/s is not finite" in warned[0].message
    assert res.t_end == pytest.approx(0.148) and len(res) == (149 if interval == "every step" else 16)
    assert (c_steps > 100 and c_reasons[-1] == "fail") if stream == "c" else c_steps == 0


def test_without_the_library_the_stretches_run_in_python(fmu_dir, tmp_path, monkeypatch, caplog, streamed):
    """No C compiler and no library built: one log line says so, every run goes on in Python with
    the same rows."""
    import dataclasses
    import logging

    src = tmp_path / "stream_c"
    src.mkdir()
    (src / "stream.c").write_text("/* a source no library was built from */\n")
    monkeypatch.setattr(cstream, "LIBRARY", dataclasses.replace(cstream.LIBRARY, source_dir=src,
                                                                 sources=("stream.c",)))
    monkeypatch.setenv("CC", str(tmp_path / "no-cc"))
    monkeypatch.setenv("RAILCART_CACHE_DIR", str(tmp_path / "cache"))
    monkeypatch.delenv("RAILCART_STREAM")  # the default: C when it can
    sc = early_events(load("full_cycle")).replace(output_interval=0.01)
    kw = dict(stop_time=1.0, fmu_dir=fmu_dir)
    with caplog.at_level(logging.WARNING, logger="railcart"):
        runs = [run(sc, progress=False, build=False, **kw) for _ in range(2)]
    lines = [r.getMessage() for r in caplog.records if "C stream" in r.getMessage()]
    assert len(lines) == 1 and "no C compiler" in lines[0] and "in Python" in lines[0], lines
    old = old_run(sc, **kw)
    for res in runs:
        assert res.ok and res.steps == 1000
        assert_same(res, old)
    assert streamed[0] > 0.9 * 2000 and streamed[1] == 0


def test_the_c_structures_are_checked_at_load():
    """A library whose rc_stream fields differ from cstream.Stream's is refused (it would read the plan
    at the wrong places)."""
    from types import SimpleNamespace

    def sizes(out):
        out[0], out[1] = 56, 8 * len(cstream.Stream._fields_)

    names = ",".join(n for n, _ in cstream.Stream._fields_)
    for layout in (names.replace("rows,log_count", "log_count,rows"), names + ",extra"):
        lib = SimpleNamespace(rc_stream_layout=lambda layout=layout: layout.encode(), rc_stream_sizes=sizes,
                              rc_stream_run=lambda s: 0)
        with pytest.raises(RuntimeError, match="rc_stream does not match cstream.Stream"):
            cstream._configure(lib)
    lib = SimpleNamespace(rc_stream_layout=lambda: names.encode(), rc_stream_sizes=sizes,
                          rc_stream_run=lambda s: 0)
    assert cstream._configure(lib) is lib


def test_the_stream_header_is_current():
    """stream_c/layout.h is what cstream declares (python -m railcart.cosim.engine.cstream writes it)."""
    assert all(h.current() for h in cstream.HEADERS)
    assert f'"{cstream.signature()}"' in cstream.HEADER.read_text()


def test_unknown_stream_is_refused(fmu_dir, monkeypatch):
    monkeypatch.setenv("RAILCART_STREAM", "fortran")
    with pytest.raises(ValueError, match="stream = 'fortran': one of c, python"):
        run(load("paper_start_lifting"), stop_time=0.01, fmu_dir=fmu_dir, progress=False, build=False)
