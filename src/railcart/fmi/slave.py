"""FMI plumbing shared by every FMU of the project (run time).

A model declares its interface as a table of ``Var`` and implements four
hooks; this base class registers the variables with pythonfmu, stores their
values in one array, validates calls, never lets a Python exception escape
(pythonfmu would turn it into fmi2Fatal and free the instance) and saves the
whole internal state for fmi2GetFMUstate.

Status channel: pythonfmu can only return OK, Discard (do_step -> False) or
Fatal. The variable ``_status`` (value reference 0, hidden from the model
description) holds the status of the last call; the project's native wrapper
(``railcart.fmi.shim``) reads it after fmi2SetupExperiment,
fmi2ExitInitializationMode, fmi2SetFMUstate and a failed fmi2DoStep and
returns fmi2Error where the model asked for it.
"""

from __future__ import annotations

import math
import traceback
from dataclasses import dataclass

import numpy as np
from pythonfmu import Fmi2Slave
from pythonfmu.enums import Fmi2Causality, Fmi2Initial, Fmi2Status, Fmi2Variability
from pythonfmu.variables import Boolean, Integer, Real, String

OK, WARNING, DISCARD, ERROR = 0, 1, 2, 3
STATUS_VR = 0
_STATUS = {OK: Fmi2Status.ok, WARNING: Fmi2Status.warning, DISCARD: Fmi2Status.discard,
           ERROR: Fmi2Status.error}
_CATEGORY = {OK: "logAll", WARNING: "logStatusWarning", DISCARD: "logStatusDiscard",
             ERROR: "logStatusError"}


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


class SlaveError(Exception):
    """An error the model reports to the master with fmi2Error."""


class Slave(Fmi2Slave):
    """Base of the project's FMUs. Subclasses set VARIABLES and the hooks."""

    VARIABLES: tuple[Var, ...] = ()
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
        n = len(self.VARIABLES) + 1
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
        #: Real inputs of the current doStep, in the order of _input_vrs (set by do_step)
        self.u = self.values[self._input_vrs]
        # sets for the hot path: one issuperset per call instead of a loop over the references
        self._settable_after = frozenset(np.flatnonzero(self._settable_after_init).tolist()) - {0}
        self._settable_before = frozenset(np.flatnonzero(self._settable_before_init).tolist()) - {0}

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

    def set_integer(self, vrs, values):
        if self._check_set(vrs):
            self.values[vrs] = values

    def set_boolean(self, vrs, values):
        if self._check_set(vrs):
            self.values[vrs] = [bool(v) for v in values]

    def set_string(self, vrs, values):
        if self._check_set(vrs):
            for vr, v in zip(vrs, values):
                self.strings[vr] = str(v)

    def get_real(self, vrs):
        if len(vrs) <= 8:  # a few scalars: cheaper than numpy's fancy indexing
            return list(map(self.values.item, vrs))
        return self.values[vrs].tolist()

    def get_integer(self, vrs):
        return [self.status if vr == STATUS_VR else int(self.values[vr]) for vr in vrs]

    def get_boolean(self, vrs):
        return [bool(self.values[vr]) for vr in vrs]

    def get_string(self, vrs):
        return [self.strings[vr] for vr in vrs]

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
            problems = self.setup()
            if problems:
                for p in problems:
                    self._log(ERROR, p)
                return
            self.initialized = True
            self._setup_values = self.values.copy()
            self._setup_strings = dict(self.strings)
            self.update_outputs()
        self._guard("fmi2ExitInitializationMode", run)

    def _params_changed(self) -> bool:
        p = self._param_vrs
        return (not np.array_equal(self.values[p], self._setup_values[p])
                or self.strings != self._setup_strings)

    def do_step(self, current_time, step_size):
        self.status = OK
        try:
            if not self.initialized:
                raise SlaveError("the FMU is not initialized (exitInitializationMode failed "
                                 "or was not called)")
            if not (0.0 < step_size < math.inf):  # False for NaN too
                raise SlaveError(f"communication step size = {step_size!r} s must be positive")
            if not math.isfinite(current_time):
                raise SlaveError(f"current time = {current_time!r} s is not finite")
            u = self.values[self._input_vrs]
            if not math.isfinite(sum(u.tolist())):  # a NaN or inf input (or an overflowing sum)
                bad = [f"{self.vars[vr].name} = {float(self.values[vr])!r}" for vr in self._input_vrs
                       if not math.isfinite(self.values[vr])]
                if bad:
                    raise SlaveError("non-finite input: " + ", ".join(bad))
            self.u = u
            status, message = self.step(float(current_time), float(step_size))
            if status in (OK, WARNING):
                self.time = current_time + step_size
                self.update_outputs()
                if message:
                    self._log(status, message, "logEvents" if status == OK else None)
                return True
            self._log(status, message)
            return False
        except SlaveError as exc:
            self._log(ERROR, f"fmi2DoStep: {exc}")
        except Exception as exc:  # noqa: BLE001
            self._log(ERROR, f"fmi2DoStep: internal error {exc!r}\n{traceback.format_exc(limit=4)}")
        return False

    # -- FMU state ------------------------------------------------------------------
    def _get_fmu_state(self):
        return {"values": self.values.tolist(), "strings": {str(k): v for k, v in self.strings.items()},
                "initialized": self.initialized, "time": self.time, "tolerance": self.tolerance,
                "start_time": self.start_time, "model": self.model_state() if self.initialized else {}}

    def _set_fmu_state(self, state):
        self.status = OK
        try:
            self.values = np.array(state["values"], float)
            self.strings = {int(k): v for k, v in state["strings"].items()}
            self.tolerance = state["tolerance"]
            self.start_time = state["start_time"]
            self.time = state["time"]
            was = state["initialized"]
            if was and (not self.initialized or self._params_changed()):
                problems = self.setup()
                if problems:
                    raise SlaveError("; ".join(problems))
                self._setup_values = self.values.copy()
                self._setup_strings = dict(self.strings)
            self.initialized = was
            if was:
                self.load_model_state(state["model"])
        except Exception as exc:  # noqa: BLE001
            self._log(ERROR, f"fmi2SetFMUstate: cannot restore the state: {exc!r}")
