"""FMI plumbing shared by every FMU of the project (ships inside each FMU).

A model declares its interface as a table of ``Var`` and implements four
hooks; this base class registers the variables with pythonfmu, stores their
values in one array, validates calls, never lets a Python exception escape
(pythonfmu would turn it into fmi2Fatal and free the instance) and saves the
whole internal state for fmi2GetFMUstate.

Status channel: pythonfmu can only return OK, Discard (do_step -> False) or
Fatal. The hidden Integer ``_status`` (value reference 0) holds the status of
the last call; the project's native wrapper (``railcart.fmi`` wrapper.c) reads
it after fmi2SetupExperiment, fmi2ExitInitializationMode, fmi2SetFMUstate and
a failed fmi2DoStep and returns fmi2Error where the model asked for it.

Native hot path: a model that has compiled code returns it from ``native()``;
the hidden String ``_plan`` (the last value reference) gives the wrapper the
address of this instance's ``plan.Plan``, which ``_publish`` keeps current at
the end of every call; reading ``_plan`` takes back what the wrapper changed
(``_pull``). See plan.h.
"""

from __future__ import annotations

import json
import math
import os
import sys
import traceback
from ctypes import addressof
from dataclasses import dataclass

import numpy as np

from . import loader as _loader
from . import plan as _plan
from .status import DISCARD, ERROR, OK, WARNING


def _pythonfmu():
    """pythonfmu's Python side: inside an FMU the copy bundled with it (loaded by the FMU's
    loader under a private name), elsewhere (building, tests) the installed package."""
    bundled = sys.modules.get(__name__.rsplit(".", 2)[0] + "._pythonfmu")
    if bundled is not None:
        return bundled.fmi2slave, bundled.enums, bundled.variables
    import pythonfmu.enums
    import pythonfmu.fmi2slave
    import pythonfmu.variables

    return pythonfmu.fmi2slave, pythonfmu.enums, pythonfmu.variables


_fmi2slave, _enums, _variables = _pythonfmu()
Fmi2Slave = _fmi2slave.Fmi2Slave
Fmi2Causality, Fmi2Initial, Fmi2Status, Fmi2Variability = (
    _enums.Fmi2Causality, _enums.Fmi2Initial, _enums.Fmi2Status, _enums.Fmi2Variability)
Boolean, Integer, Real, String = _variables.Boolean, _variables.Integer, _variables.Real, _variables.String

STATUS_VR = 0
_STATUS = {OK: Fmi2Status.ok, WARNING: Fmi2Status.warning, DISCARD: Fmi2Status.discard,
           ERROR: Fmi2Status.error}
_CATEGORY = {OK: "logAll", WARNING: "logStatusWarning", DISCARD: "logStatusDiscard",
             ERROR: "logStatusError"}
STATE_FORMAT = "railcart-state-1"
#: RAILCART_HOT_PATH=0 in the environment keeps every call in Python (to compare the two paths)
HOT_PATH = os.environ.get("RAILCART_HOT_PATH", "1") != "0"


@dataclass(frozen=True)
class Var:
    """One FMI variable: the interface table of a model is a tuple of these."""

    name: str
    type: str = "Real"  # Real, Integer, Boolean, String
    causality: str = "output"  # parameter, input, output, local
    variability: str = "continuous"  # fixed, tunable, discrete, continuous
    initial: str | None = None  # exact, calculated or None (FMI default)
    start: float | int | bool | str | None = None
    unit: str | None = None
    description: str = ""
    min: float | None = None
    max: float | None = None
    #: the unit a tool shows it in (a DisplayUnit of ``unit`` in railcart.fmi.units.DISPLAY_UNITS)
    display_unit: str | None = None
    #: outputs: the inputs it depends on at the same communication point (ModelStructure)
    depends: tuple[str, ...] = ()

    def range_problem(self, value: float, what: str) -> str | None:
        """A message naming the variable, the value and its declared range, or None."""
        if not math.isfinite(value):
            return f"{what} {self.name} = {value!r} {self.unit or ''} is not finite".replace("  ", " ")
        unit = f" {self.unit}" if self.unit else ""
        if self.min is not None and value < self.min:
            return f"{what} {self.name} = {value!r}{unit} is below its minimum {self.min!r}{unit}"
        if self.max is not None and value > self.max:
            return f"{what} {self.name} = {value!r}{unit} is above its maximum {self.max!r}{unit}"
        return None


class SlaveError(Exception):
    """An error the model reports to the master with fmi2Error."""


class Slave(Fmi2Slave):
    """Base of the project's FMUs. Subclasses set VARIABLES and the hooks."""

    VARIABLES: tuple[Var, ...] = ()
    #: names of the inputs/outputs in the order of native().inp / native().out
    NATIVE_INPUTS: tuple[str, ...] = ()
    NATIVE_OUTPUTS: tuple[str, ...] = ()
    log_categories = {
        **Fmi2Slave.log_categories,
        "logEvents": "Events inside a step: stick-slip transitions, limits reached.",
    }

    # -- hooks for the model ------------------------------------------------
    def setup(self) -> list[str]:
        """Called at exitInitializationMode: check parameters, build the model.

        Returns the problems found (each names the variable and its value).
        """
        return []

    def step(self, t: float, h: float) -> tuple[int, str]:
        """Advance from t by h with the current inputs; returns (status, message)."""
        raise NotImplementedError

    def update_outputs(self) -> None:
        """Write the outputs into the value store."""

    def model_state(self) -> dict:
        """JSON-serializable internal state besides the variable values."""
        return {}

    def load_model_state(self, state: dict) -> None:
        pass

    def check_model_state(self, state: dict, values: dict[str, float]) -> None:
        """Raise SlaveError if a saved model state (model_state's form) cannot be loaded; values:
        the saved variables' values by name (finite: checked before), the parameters it goes with."""

    def native(self) -> _plan.Native | None:
        """The compiled model for the wrapper's hot path, or None (Python handles every call)."""
        return None

    def pulled(self) -> None:
        """Called after the values were taken back from the native path."""

    # -- construction ---------------------------------------------------------
    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.author = "railcart"
        self.license = "MIT"
        self.status = OK
        self.initialized = False
        self.tolerance: float | None = None
        self.start_time = 0.0
        self.time = 0.0
        self.spec = {v.name: v for v in self.VARIABLES}
        self.vr: dict[str, int] = {}
        self.register_variable(Integer("_status", causality=Fmi2Causality.local,
                                       variability=Fmi2Variability.discrete,
                                       initial=Fmi2Initial.calculated,
                                       getter=lambda: self.status))
        n = len(self.VARIABLES) + 2
        self.values = np.zeros(n)  # Real, Integer and Boolean values by value reference
        self.strings: dict[int, str] = {}
        for var in self.VARIABLES:
            vr = len(self.vars)
            self.vr[var.name] = vr
            if var.type == "String":
                self.strings[vr] = str(var.start or "")
            elif var.start is not None:
                self.values[vr] = float(var.start)
            self.register_variable(self._pythonfmu_variable(var, vr), nested=False)
        #: value reference of the hidden String "_plan" (after every model variable)
        self.plan_vr = len(self.vars)
        self.register_variable(String("_plan", causality=Fmi2Causality.local,
                                      variability=Fmi2Variability.discrete,
                                      initial=Fmi2Initial.calculated, getter=self._plan_address))
        self._settable_after_init = np.zeros(n, bool)
        self._settable_before_init = np.zeros(n, bool)
        for var in self.VARIABLES:
            vr = self.vr[var.name]
            self._settable_before_init[vr] = (
                var.causality in ("parameter", "input") or var.initial in ("exact", "approx"))
            self._settable_after_init[vr] = var.causality == "input" or (
                var.causality == "parameter" and var.variability == "tunable")
        self._param_vrs = np.array([self.vr[v.name] for v in self.VARIABLES
                                    if v.causality == "parameter" and v.type != "String"], int)
        self._setup_values = self.values.copy()
        self._setup_strings = dict(self.strings)
        self._input_vrs = np.array([self.vr[v.name] for v in self.VARIABLES
                                    if v.causality == "input" and v.type == "Real"], int)
        self._inputs = [v for v in self.VARIABLES if v.causality == "input"]
        self._bounded_inputs = [(self.vr[v.name], v) for v in self._inputs
                                if v.min is not None or v.max is not None]
        #: Real inputs of the current doStep, in the order of _input_vrs (set by do_step)
        self.u = self.values[self._input_vrs]
        # sets for the hot path: one issuperset per call instead of a loop over the references
        self._settable_after = frozenset(np.flatnonzero(self._settable_after_init).tolist()) - {0}
        self._settable_before = frozenset(np.flatnonzero(self._settable_before_init).tolist()) - {0}
        # the native plan (plan.h): fixed value references, pointers set by _publish
        self._native_in = np.array([self.vr[n] for n in self.NATIVE_INPUTS], int)
        self._native_out = np.array([self.vr[n] for n in self.NATIVE_OUTPUTS], int)
        self.plan = _plan.new_plan(self._native_in.tolist(), self._native_out.tolist())
        self._attached: _plan.Native | None = None
        if (note := _loader.untested_python()) is not None:  # every instance says it (loader: versions)
            self.log(f"{type(self).__name__}: {note}", Fmi2Status.warning, "logStatusWarning")

    def _pythonfmu_variable(self, var: Var, vr: int):
        kind = {"Real": Real, "Integer": Integer, "Boolean": Boolean, "String": String}[var.type]
        cast = {"Real": float, "Integer": int, "Boolean": bool, "String": str}[var.type]
        if var.type == "String":
            getter = lambda: self.strings[vr]  # noqa: E731
        else:
            getter = lambda: cast(self.values[vr])  # noqa: E731
        return kind(
            var.name,
            causality=getattr(Fmi2Causality, var.causality),
            variability=getattr(Fmi2Variability, var.variability),
            initial=getattr(Fmi2Initial, var.initial) if var.initial else None,
            description=var.description or None,
            getter=getter,
            setter=lambda value: None,  # values are set through set_* below
        )

    # -- values -----------------------------------------------------------------
    def __getitem__(self, name: str) -> float:
        return float(self.values[self.vr[name]])

    def __setitem__(self, name: str, value: float) -> None:
        self.values[self.vr[name]] = value

    def string(self, name: str) -> str:
        return self.strings[self.vr[name]]

    def _check_set(self, vrs) -> bool:
        allowed = self._settable_after if self.initialized else self._settable_before
        if allowed.issuperset(vrs):
            return True
        bad = [vr for vr in vrs if vr not in allowed]
        if bad:
            names = ", ".join(self.vars[vr].name if vr in self.vars else str(vr) for vr in bad)
            when = "after initialization" if self.initialized else "before initialization"
            self._log(ERROR, f"cannot set {names} {when}: ignored")
            return False
        return True

    def set_real(self, vrs, values):
        if self._check_set(vrs):
            if len(vrs) <= 8:  # a few scalars: cheaper than numpy's fancy indexing
                store = self.values
                for vr, x in zip(vrs, values):
                    store[vr] = x
            else:
                self.values[vrs] = values
        self._publish()

    def set_integer(self, vrs, values):
        if self._check_set(vrs):
            self.values[vrs] = values
        self._publish()

    def set_boolean(self, vrs, values):
        if self._check_set(vrs):
            self.values[vrs] = [bool(v) for v in values]
        self._publish()

    def set_string(self, vrs, values):
        if self._check_set(vrs):
            for vr, v in zip(vrs, values):
                self.strings[vr] = str(v)
        self._publish()

    def get_real(self, vrs):
        if len(vrs) <= 8:  # a few scalars: cheaper than numpy's fancy indexing
            return list(map(self.values.item, vrs))
        return self.values[vrs].tolist()

    def get_integer(self, vrs):
        return [self.status if vr == STATUS_VR else int(self.values[vr]) for vr in vrs]

    def get_boolean(self, vrs):
        return [bool(self.values[vr]) for vr in vrs]

    def get_string(self, vrs):
        return [self._plan_address() if vr == self.plan_vr else self.strings[vr] for vr in vrs]

    # -- the native plan ----------------------------------------------------------
    def _plan_address(self) -> str:
        """The getter of "_plan": takes back what the wrapper changed, then the plan's address."""
        self._pull()
        return f"{addressof(self.plan):#x}"

    def _pull(self) -> None:
        p = self.plan
        if not p.dirty:
            return
        native = self._attached
        if native is not None:
            self.values[self._native_in] = native.inp
            self.values[self._native_out] = native.out
        self.time = p.t
        p.dirty = 0
        self.pulled()

    def _inputs_usable(self) -> bool:
        if not math.isfinite(sum(self.values[self._input_vrs].tolist())):
            return False
        return all(v.range_problem(float(self.values[vr]), "input") is None
                   for vr, v in self._bounded_inputs)

    def _publish(self) -> None:
        """Hand the current values to the native plan; activate it if the hot path may run."""
        p = self.plan
        native = self.native() if HOT_PATH and self.initialized and self.status <= WARNING else None
        if native is None:
            p.active = 0
            return
        if native is not self._attached:
            p.active = 0
            _plan.attach(p, native)
            self._attached = native
        native.inp[:] = self.values[self._native_in]
        native.out[:] = self.values[self._native_out]
        p.t = self.time
        p.dirty = 0
        p.active = int(self._inputs_usable())

    def _drop_native(self) -> None:
        """Before the model replaces its compiled objects: the wrapper must not use them."""
        _plan.detach(self.plan)
        self._attached = None

    # -- logging and status ---------------------------------------------------
    def _log(self, status: int, msg: str, category: str | None = None) -> None:
        self.log(msg.replace("%", "%%"), _STATUS[status], category or _CATEGORY[status])
        self.status = max(self.status, status)

    def _guard(self, what: str, fn, *args):
        """Run fn; turn any exception into a logged fmi2Error."""
        self.status = OK
        try:
            return fn(*args)
        except SlaveError as exc:
            self._log(ERROR, f"{what}: {exc}")
        except Exception as exc:  # noqa: BLE001 - must never reach pythonfmu
            tb = traceback.format_exc(limit=4)
            self._log(ERROR, f"{what}: internal error {exc!r}\n{tb}")
        return None

    def input_problems(self) -> list[str]:
        """Every input that is not finite or outside its declared range."""
        out = []
        for var in self._inputs:
            if var.type in ("Real", "Integer"):
                msg = var.range_problem(float(self.values[self.vr[var.name]]), "input")
                if msg:
                    out.append(msg)
        return out

    # -- FMI calls --------------------------------------------------------------
    def setup_experiment(self, start_time, stop_time, tolerance):
        def run():
            if tolerance is not None and not (math.isfinite(tolerance) and 0 < tolerance < 1):
                raise SlaveError(f"tolerance = {tolerance!r} must lie in (0, 1)")
            if not math.isfinite(start_time):
                raise SlaveError(f"start time = {start_time!r} is not finite")
            self.tolerance = tolerance
            self.start_time = self.time = float(start_time)
        self._guard("fmi2SetupExperiment", run)

    def exit_initialization_mode(self):
        def run():
            problems = self.input_problems()
            problems += self.setup() if not problems else []
            if problems:
                for p in problems:
                    self._log(ERROR, p)
                return
            self.initialized = True
            self._setup_values = self.values.copy()
            self._setup_strings = dict(self.strings)
            self.update_outputs()
        self._guard("fmi2ExitInitializationMode", run)
        self._publish()

    def terminate(self):
        self.plan.active = 0

    def _params_changed(self) -> bool:
        p = self._param_vrs
        return (not np.array_equal(self.values[p], self._setup_values[p])
                or self.strings != self._setup_strings)

    def do_step(self, current_time, step_size):
        self.status = OK
        ok = False
        try:
            if not self.initialized:
                raise SlaveError("the FMU is not initialized (exitInitializationMode failed "
                                 "or was not called)")
            if not (0.0 < step_size < math.inf):  # False for NaN too
                raise SlaveError(f"communication step size = {step_size!r} s must be positive")
            if not math.isfinite(current_time):
                raise SlaveError(f"current time = {current_time!r} s is not finite")
            if current_time + step_size == current_time:
                raise SlaveError(f"communication step size = {step_size!r} s is below the time "
                                 f"resolution at t = {current_time!r} s (t + h == t in double precision)")
            u = self.values[self._input_vrs]
            if not math.isfinite(sum(u.tolist())):  # a NaN or inf input (or an overflowing sum)
                bad = [f"{self.vars[vr].name} = {float(self.values[vr])!r}" for vr in self._input_vrs
                       if not math.isfinite(self.values[vr])]
                if bad:
                    raise SlaveError("non-finite input: " + ", ".join(bad))
            for vr, var in self._bounded_inputs:
                msg = var.range_problem(float(self.values[vr]), "input")
                if msg:
                    raise SlaveError(msg)
            self.u = u
            status, message = self.step(float(current_time), float(step_size))
            if status in (OK, WARNING):
                self.time = current_time + step_size
                self.update_outputs()
                if message:
                    self._log(status, message, "logEvents" if status == OK else None)
                ok = True
            else:
                self._log(status, message)
        except SlaveError as exc:
            self._log(ERROR, f"fmi2DoStep: {exc}")
        except Exception as exc:  # noqa: BLE001
            self._log(ERROR, f"fmi2DoStep: internal error {exc!r}\n{traceback.format_exc(limit=4)}")
        self._publish()
        return ok

    # -- FMU state ------------------------------------------------------------------
    def _get_fmu_state(self):
        return {"format": STATE_FORMAT, "values": self.values.tolist(),
                "strings": {str(k): v for k, v in self.strings.items()},
                "initialized": self.initialized, "time": self.time, "tolerance": self.tolerance,
                "start_time": self.start_time, "model": self.model_state() if self.initialized else {}}

    @staticmethod
    def _fmu_state_to_bytes(state) -> bytes:
        return json.dumps(state, allow_nan=False).encode("utf-8")

    @staticmethod
    def _fmu_state_from_bytes(data: bytes):
        """Never raises (pythonfmu would make that fmi2Fatal): bad bytes give a state that
        fmi2SetFMUstate refuses with fmi2Error."""
        try:
            state = json.loads(bytes(data).decode("utf-8"), parse_constant=_no_constant)
            if not isinstance(state, dict):
                raise ValueError("not a JSON object")
            return state
        except Exception as exc:  # noqa: BLE001
            return {"format": "invalid", "problem": f"{type(exc).__name__}: {exc}"}

    def _check_state(self, state) -> None:
        """Raise SlaveError unless state is a complete, finite state of this FMU."""
        if not isinstance(state, dict) or state.get("format") != STATE_FORMAT:
            why = state.get("problem", "unknown format") if isinstance(state, dict) else type(state).__name__
            raise SlaveError(f"not a saved state of this FMU ({why})")
        values = state.get("values")
        if not isinstance(values, list) or len(values) != len(self.values) \
                or not all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in values):
            raise SlaveError(f"the saved values are not {len(self.values)} numbers")
        bad = [self.vars[i].name if i in self.vars else str(i)
               for i, x in enumerate(values) if not math.isfinite(x)]
        if bad:
            raise SlaveError(f"non-finite saved values: {', '.join(bad)}")
        strings = state.get("strings")
        if not isinstance(strings, dict) or set(strings) != {str(k) for k in self.strings} \
                or not all(isinstance(v, str) for v in strings.values()):
            raise SlaveError("the saved String values do not match the FMU's variables")
        for key in ("time", "start_time"):
            if not (isinstance(state.get(key), (int, float)) and math.isfinite(state[key])):
                raise SlaveError(f"saved {key} = {state.get(key)!r} is not a finite number")
        tol = state.get("tolerance")
        if tol is not None and not (isinstance(tol, (int, float)) and 0 < tol < 1):
            raise SlaveError(f"saved tolerance = {tol!r} is not in (0, 1)")
        if not isinstance(state.get("initialized"), bool) or not isinstance(state.get("model"), dict):
            raise SlaveError("the saved state lacks its model part")
        if state["initialized"]:
            self.check_model_state(state["model"], {name: values[vr] for name, vr in self.vr.items()})

    def _set_fmu_state(self, state):
        """Restore a state; a state that cannot be restored leaves the instance as it was."""
        self.status = OK
        keep = (self.values.copy(), dict(self.strings), self.tolerance, self.start_time, self.time,
                self.initialized, self.model_state() if self.initialized else None,
                self._setup_values, self._setup_strings)
        rebuilt = False
        try:
            self._check_state(state)
            self.values = np.array(state["values"], float)
            self.strings = {int(k): v for k, v in state["strings"].items()}
            self.tolerance = state["tolerance"]
            self.start_time = float(state["start_time"])
            self.time = float(state["time"])
            was = state["initialized"]
            if was and (not self.initialized or self._params_changed()):
                rebuilt = True
                problems = self.setup()
                if problems:
                    raise SlaveError("; ".join(problems))
                self._setup_values = self.values.copy()
                self._setup_strings = dict(self.strings)
            self.initialized = was
            if was:
                self.load_model_state(state["model"])
        except Exception as exc:  # noqa: BLE001
            (self.values, self.strings, self.tolerance, self.start_time, self.time, self.initialized,
             model, self._setup_values, self._setup_strings) = keep
            if rebuilt and self.initialized:
                self.setup()  # the model of the parameters it had
            if model is not None:
                self.load_model_state(model)
            why = str(exc) if isinstance(exc, SlaveError) else repr(exc)
            self._log(ERROR, f"fmi2SetFMUstate: cannot restore the state: {why}; the instance is "
                             "unchanged")
        self._publish()


def _no_constant(name: str):
    raise ValueError(f"{name} in a saved state")
