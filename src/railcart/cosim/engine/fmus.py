"""FMU instances for the master: fmpy's FMU2Slave with the FMU's log captured, variables by name.

Also finds (and builds when missing or out of date) the project's FMUs.
"""

from __future__ import annotations

import atexit
import itertools
import shutil
from ctypes import CFUNCTYPE, addressof, byref, c_double, c_int, c_size_t, c_uint, c_void_p
from pathlib import Path

from railcart import paths
from railcart.cosim.results.result import LogRecord
from railcart.runtime.status import Status
from railcart.system import MODELS

STATUS = tuple(s.label for s in Status)  # the labels by fmi2Status
WARNING = int(Status.WARNING)  # a status above it is a failed call (a plain int: the hot loops compare it)

# raw FMI 2.0 function types (fmi2Boolean is an int); the pointers come from fmpy's loaded library.
# The arrays are passed as void pointers: a ctypes array or a plain address (an int, the cheapest
# argument to convert: about 0.5 us less per call than a typed pointer).
_ARRAY_IO = CFUNCTYPE(c_int, c_void_p, c_void_p, c_size_t, c_void_p)  # (component, vr[], n, value[])
_DO_STEP = CFUNCTYPE(c_int, c_void_p, c_double, c_double, c_int)
_RAW = {**dict.fromkeys(("fmi2GetReal", "fmi2SetReal", "fmi2GetInteger", "fmi2SetInteger",
                         "fmi2GetBoolean", "fmi2SetBoolean"), _ARRAY_IO), "fmi2DoStep": _DO_STEP}
_GETTER = {"Real": ("fmi2GetReal", c_double), "Integer": ("fmi2GetInteger", c_int),
           "Enumeration": ("fmi2GetInteger", c_int), "Boolean": ("fmi2GetBoolean", c_int)}
_SETTER = {"Real": ("fmi2SetReal", c_double), "Integer": ("fmi2SetInteger", c_int),
           "Enumeration": ("fmi2SetInteger", c_int), "Boolean": ("fmi2SetBoolean", c_int)}
_CAST = {"Real": float, "Integer": int, "Enumeration": int, "Boolean": bool}


class EchoLog(list):
    """A run's log (a list of LogRecord) that also writes each message as it arrives, as
    ``[instance] category: message`` (one line; a message of several lines joined by " | "), to
    stream (default: sys.stderr at the time of writing)."""

    def __init__(self, stream=None):
        super().__init__()
        self.stream = stream

    def append(self, record: LogRecord) -> None:
        super().append(record)
        import sys

        text = " | ".join(line.rstrip() for line in str(record.message).splitlines() if line.strip())
        status = STATUS[record.status] if 0 <= record.status < 6 else str(record.status)
        category = record.category or status
        out = self.stream or sys.stderr
        out.write(f"[{record.instance}] {category}: {text}\n")
        out.flush()


def categories(path: Path) -> list[str]:
    """The log categories the FMU at path declares (its modelDescription's LogCategories)."""
    return [c.name for c in model_description(Path(path)).logCategories]


def check_categories(wanted, fmus) -> list[str]:
    """wanted (names, or a comma-separated text; empty: all) as a list, each declared by at least
    one of the FMUs (paths); ValueError naming an unknown one and the FMUs' own."""
    if isinstance(wanted, str):
        wanted = [wanted]
    names = [n.strip() for w in (wanted or ()) for n in str(w).split(",") if n.strip()]
    own = list(dict.fromkeys(c for f in fmus for c in categories(f)))
    unknown = [n for n in names if n not in own]
    if unknown:
        raise ValueError(f"--fmi-logging: no log category {', '.join(map(repr, unknown))} in the FMUs; "
                         f"theirs: {', '.join(own)}")
    return names


class FMUCallError(RuntimeError):
    """An FMI call failed; the message is the FMU's own log message for that call."""

    def __init__(self, instance: str, function: str, status: int, messages: list[LogRecord], time=None):
        self.instance, self.function, self.status, self.time = instance, function, status, time
        self.messages = messages
        label = STATUS[status] if 0 <= status < 6 else str(status)
        text = "; ".join(r.message for r in messages if r.status >= 1) or \
            "; ".join(r.message for r in messages) or "(the FMU logged no message)"
        at = f" at t = {time:.6g} s" if time is not None else ""
        super().__init__(f"{instance}: {function}{at} returned {label}: {text}")


# ---- extraction, cached per process ---------------------------------------------------
_extracted: dict[tuple, str] = {}


def _cleanup():
    for d in _extracted.values():
        shutil.rmtree(d, ignore_errors=True)


atexit.register(_cleanup)


def extract(path: Path) -> str:
    """Unzipped FMU folder, one per FMU file version and process (removed at exit)."""
    from fmpy import extract as fmpy_extract

    st = path.stat()
    key = (str(path.resolve()), st.st_mtime_ns, st.st_size)
    if key not in _extracted or not Path(_extracted[key]).is_dir():
        _extracted[key] = fmpy_extract(str(path))
    return _extracted[key]


_descriptions: dict[tuple, object] = {}


def model_description(path: Path):
    """fmpy's ModelDescription of an FMU, read once per FMU file version and process (shared:
    do not change it)."""
    from fmpy import read_model_description

    st = path.stat()
    key = (str(path.resolve()), st.st_mtime_ns, st.st_size)
    if key not in _descriptions:
        _descriptions[key] = read_model_description(str(path))
    return _descriptions[key]


# ---- the logger ------------------------------------------------------------------------
# fmpy's native logger proxy (which formats the variadic message) keeps one Python callback
# for the whole process, the one registered last; so every instance uses this one dispatcher,
# which routes each message by the instance name it carries.
# A route may carry a counter (a ctypes int64 array of 1) that counts the messages appended:
# code that calls the FMI functions outside Python (the master's C stream) reads it before a call
# to know which messages that call logged.
_routes: dict[str, tuple[str, list, object]] = {}
_counter = itertools.count(1)


def _dispatch(env, instance, status, category, message):
    key = instance.decode(errors="replace") if instance else ""
    name, log, count = _routes.get(key, (key, None, None))
    if log is not None:
        log.append(LogRecord(name, int(status), category.decode(errors="replace") if category else "",
                             message.decode(errors="replace") if message else ""))
        if count is not None:
            count[0] += 1


_logger = None


def _callbacks():
    from fmpy.fmi2 import defaultCallbacks, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE
    from fmpy.logging import addLoggerProxy

    global _logger
    if _logger is None:
        _logger = fmi2CallbackLoggerTYPE(_dispatch)
    cb = fmi2CallbackFunctions()
    cb.logger = _logger
    cb.allocateMemory = defaultCallbacks.allocateMemory
    cb.freeMemory = defaultCallbacks.freeMemory
    addLoggerProxy(byref(cb))
    return cb


# ---- one instance ---------------------------------------------------------------------
class Instance:
    """One co-simulation instance of an FMU, its variables by name, its log kept."""

    def __init__(self, path: Path, name: str, log: list[LogRecord]):
        from fmpy.fmi2 import FMU2Slave

        self.path, self.name, self.log = Path(path), name, log
        self.md = model_description(self.path)
        self.variables = {v.name: v for v in self.md.modelVariables}
        self.vr = {n: v.valueReference for n, v in self.variables.items()}
        self.types = {n: v.type for n, v in self.variables.items()}
        self.units = {n: (v.unit or (v.declaredType.unit if v.declaredType else None) or "")
                      for n, v in self.variables.items()}

        self._key = f"{name}-{next(_counter)}"  # unique in the process, for the log routing
        _routes[self._key] = (name, log, None)
        self._callbacks = _callbacks()  # kept alive with the instance
        self.fmu = FMU2Slave(guid=self.md.guid, unzipDirectory=extract(self.path),
                             modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName=self._key)
        self._live = False
        #: whether fmi2Terminate is allowed (FMI 2.0: after initialization, not after an fmi2Error or
        #: fmi2Fatal); set by the master once fmi2ExitInitializationMode succeeded
        self.stepping = False
        self.call("fmi2Instantiate", lambda: self.fmu.instantiate(callbacks=self._callbacks, loggingOn=True))
        self._live = True
        self.component = self.fmu.component  # the fmi2Component (an address)
        self._fn = {name: proto((name, self.fmu.dll)) for name, proto in _RAW.items()}

    def names(self, causality: str) -> list[str]:
        return [v.name for v in self.md.modelVariables if v.causality == causality]

    def call(self, function: str, fn, time: float | None = None):
        """Run an FMI call; a failure raises FMUCallError with what the FMU logged during it."""
        from fmpy.fmi1 import FMICallException

        mark = len(self.log)
        try:
            return fn()
        except FMICallException as exc:
            if exc.status >= 3:
                self.stepping = False
            raise FMUCallError(self.name, exc.function, exc.status, self.log[mark:], time) from None
        except Exception as exc:  # instantiate raises a plain Exception
            self.stepping = False
            raise FMUCallError(self.name, function, 4, self.log[mark:] or
                               [LogRecord(self.name, 4, "", str(exc))], time) from None

    def set(self, values: dict[str, float | int | bool | str]) -> None:
        """Set variables by name, each with the setter of its type (one call per type, in the order
        the types first appear)."""
        by_type: dict[str, tuple[list, list]] = {}
        for name, value in values.items():
            vrs, vals = by_type.setdefault(self.types[name], ([], []))
            vrs.append(self.vr[name])
            vals.append(value)
        for typ, (vrs, vals) in by_type.items():
            if typ == "String":
                self.call("fmi2SetString", lambda v=vrs, x=vals: self.fmu.setString(v, [str(a) for a in x]))
                continue
            function, ctype = _SETTER[typ]
            cast = _CAST[typ]
            n = len(vrs)
            mark = len(self.log)
            try:
                arrays = (c_uint * n)(*vrs), (ctype * n)(*[cast(a) for a in vals])
            except Exception as exc:  # a value of the wrong kind: reported like a failed call
                raise FMUCallError(self.name, function, 4, [LogRecord(self.name, 4, "", str(exc))]) from None
            status = self._fn[function](self.component, arrays[0], n, arrays[1])
            if status > WARNING:
                self._fail(function, status, None, mark)

    # -- the hot path: prebuilt ctypes arrays, raw FMI functions ---------------------------
    # Each accessor below is built once; a call fills its prebuilt arrays and calls the FMU's
    # function pointer directly (no per-call wrapper, no array built per call). A status worse
    # than fmi2Warning raises FMUCallError with the messages the FMU logged during the call.

    def _fail(self, function: str, status: int, time, mark: int):
        if status >= 3:  # fmi2Error, fmi2Fatal: no fmi2Terminate any more
            self.stepping = False
        raise FMUCallError(self.name, function, status, self.log[mark:], time)

    fail = _fail  # for loops calling raw(): raise for the call that returned status (log from mark)

    def raw(self, function: str):
        """The FMU's function pointer: fmi2Get*/fmi2Set* as fn(component, vr[], n, value[]) taking
        ctypes arrays or their addresses (ints), fmi2DoStep as fn(component, t, h, 1); returns the
        status. For a caller's own loop; check the status (> fmi2Warning: ``fail``)."""
        return self._fn[function]

    def vr_array(self, names: list[str]):
        """The value references of names as a ctypes array (keep it alive while it is used)."""
        return (c_uint * len(names))(*[self.vr[k] for k in names])

    def getter(self, names: list[str]):
        """A function returning the values of names (floats; Booleans as 0/1) as a new list in
        that order: one call per variable type."""
        groups: dict[str, tuple[list, list]] = {}
        for k, name in enumerate(names):
            idx, vrs = groups.setdefault(self.types[name], ([], []))
            idx.append(k)
            vrs.append(self.vr[name])
        comp, log = self.component, self.log
        plan, order = [], []
        for typ, (idx, vrs) in groups.items():
            function, ctype = _GETTER[typ]
            n = len(vrs)
            plan.append((self._fn[function], function, (c_uint * n)(*vrs), n, (ctype * n)(), typ != "Real"))
            order += idx
        if len(plan) == 1 and not plan[0][5] and order == list(range(len(names))):
            fn, function, vr_arr, n, vals, _ = plan[0]
            a_vrs, a_vals = addressof(vr_arr), addressof(vals)

            def get_reals() -> list[float]:  # the common case: Reals only, in order
                mark = len(log)
                status = fn(comp, a_vrs, n, a_vals)
                if status > WARNING:
                    self._fail(function, status, None, mark)
                return vals[:]  # (a slice: iterating a ctypes array costs ~0.5 us per value)
            get_reals.arrays = vr_arr, vals
            return get_reals
        # position of each name's value in the concatenation of the groups' values
        where = [0] * len(names)
        for pos, k in enumerate(order):
            where[k] = pos

        def get() -> list[float]:
            got: list[float] = []
            for fn, function, vr_arr, n, vals, to_float in plan:
                mark = len(log)
                status = fn(comp, vr_arr, n, vals)
                if status > WARNING:
                    self._fail(function, status, None, mark)
                got += map(float, vals[:]) if to_float else vals[:]
            return [got[p] for p in where]
        return get

    def stepper(self):
        """A function (t, h) doing fmi2DoStep; a failure raises FMUCallError naming t."""
        fn, comp, log = self._fn["fmi2DoStep"], self.component, self.log

        def step(t: float, h: float) -> None:
            mark = len(log)
            status = fn(comp, t, h, 1)  # noSetFMUStatePriorToCurrentPoint = fmi2True, as fmpy
            if status > WARNING:
                self._fail("fmi2DoStep", status, t, mark)
        return step

    def debug_logging(self, wanted: list[str]) -> None:
        """fmi2SetDebugLogging(fmi2True, the categories of wanted this FMU declares): all of them when
        wanted is empty; none (only messages of fmi2Warning and worse, which an FMU always sends) when
        it declares none of them. FMUCallError if the FMU refuses."""
        own = [c.name for c in self.md.logCategories]
        mine = [c for c in wanted if c in own]
        on = not wanted or bool(mine)
        self.call("fmi2SetDebugLogging", lambda: self.fmu.setDebugLogging(on, mine))

    def attach(self, name: str, log: list[LogRecord]) -> None:
        """Report under ``name`` into ``log`` from now on (an instance kept for another run); no
        message counter."""
        self.name, self.log = name, log
        _routes[self._key] = (name, log, None)

    def count_messages(self, counter) -> None:
        """Add 1 to counter[0] (a ctypes int64 array) for every message logged into ``log`` from now
        on, until the next ``attach``; None: no counting."""
        _routes[self._key] = (self.name, self.log, counter)

    def reset(self) -> None:
        """fmi2Reset: the instance as just instantiated (start values, no state), still loaded;
        FMUCallError if the FMU refuses."""
        self.stepping = False
        self.call("fmi2Reset", self.fmu.reset)

    @property
    def live(self) -> bool:
        """Whether the instance is instantiated (not yet closed)."""
        return self._live

    def close(self) -> None:
        if not self._live:
            return
        self._live = False
        calls = (self.fmu.terminate, self.fmu.freeInstance) if self.stepping else (self.fmu.freeInstance,)
        self.stepping = False
        for fn in calls:
            try:
                fn()
            except Exception:  # noqa: BLE001 - an instance that failed may refuse terminate
                if fn == self.fmu.freeInstance:
                    try:
                        self.fmu.freeLibrary()
                    except Exception:  # noqa: BLE001
                        pass
        _routes.pop(self._key, None)


class Instances:
    """FMU instances kept loaded between runs, for a process that runs many (a study's worker).

    ``Master``/``run(..., instances=pool)`` take their instances from here and hand them back
    after the run; a handed-back instance is reset (fmi2Reset) and kept, one that cannot be
    reset is freed. Instances are kept per FMU file version (path, size, mtime): a rebuilt FMU
    gets new ones. Thread-safe: each run takes its own instances. ``opened`` counts the
    instantiations, ``resets`` the resets so far.
    """

    def __init__(self):
        import threading

        self._free: dict[tuple, list[Instance]] = {}
        self._lock = threading.Lock()
        self.opened = 0
        self.resets = 0

    @staticmethod
    def _key(path: Path) -> tuple:
        st = Path(path).stat()
        return str(Path(path).resolve()), st.st_mtime_ns, st.st_size

    def take(self, path: Path, name: str, log: list[LogRecord]) -> Instance:
        """A kept instance of the FMU at path (reset, reporting as name into log), else a new one."""
        key = self._key(path)
        with self._lock:
            for old in [k for k in self._free if k[0] == key[0] and k != key]:  # the FMU was rebuilt
                for inst in self._free.pop(old):
                    inst.close()
            kept = self._free.get(key)
            inst = kept.pop() if kept else None
        if inst is not None:
            inst.attach(name, log)
            return inst
        inst = Instance(path, name, log)
        inst.pool_key = key
        with self._lock:
            self.opened += 1
        return inst

    def give(self, inst: Instance) -> bool:
        """Reset inst and keep it for the next take (True); freed if the reset fails (False)."""
        if not inst.live:
            return False
        inst.attach(inst.name, [])  # messages of the reset are nobody's
        try:
            inst.reset()
        except FMUCallError:
            inst.close()
            return False
        with self._lock:
            self.resets += 1
            self._free.setdefault(inst.pool_key, []).append(inst)
        return True

    def kept(self) -> int:
        """Instances waiting for a run."""
        with self._lock:
            return sum(len(v) for v in self._free.values())

    def close(self) -> None:
        """Free every kept instance."""
        with self._lock:
            free, self._free = self._free, {}
        for insts in free.values():
            for inst in insts:
                inst.close()

    def __enter__(self) -> Instances:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


# ---- the project's FMUs ---------------------------------------------------------------
def default_dir() -> Path:
    """build/ of the checkout, else of the current directory (``railcart.paths.build_dir``)."""
    return paths.build_dir()


def _sources(model: str) -> list[Path]:
    """The files an FMU is built from (its model folder, what it bundles, the build code)."""
    from railcart.fmi import builder

    spec = builder.ModelSpec(model, paths.fmu_src() / model, {})
    files = list(spec.folder.glob("*"))
    files += [builder.PACKAGE_DIR / rel for rel in builder.runtime_files(spec)]
    fmi = builder.PACKAGE_DIR / "fmi"
    files += list(fmi.glob("*.py")) + list(fmi.glob("*.c"))
    return [f for f in files if f.is_file()]


def stale(fmu: Path, model: str) -> str | None:
    """Why fmu must be (re)built, or None."""
    if not fmu.is_file():
        return f"{fmu} does not exist"
    try:
        sources = _sources(model)
    except FileNotFoundError:
        return None  # no sources to build from: use what is there
    newer = [s for s in sources if s.stat().st_mtime > fmu.stat().st_mtime]
    if newer:
        return f"{newer[0].name} is newer than {fmu.name}"
    return None


#: which build of the FMUs a run uses: the pythonfmu FMUs (build/) or the standalone ones in C
#: (build/standalone/, railcart.fmi.standalone); ``railcart simulate --fmus``
BUILDS = ("pythonfmu", "standalone")


def folder_of(dest: Path, build: str = "pythonfmu") -> Path:
    """Where the FMUs of a build are, under the build folder dest."""
    from railcart.fmi import builder

    if build not in BUILDS:
        raise ValueError(f"fmus = {build!r}: choose one of {', '.join(BUILDS)}")
    return dest / builder.STANDALONE_DIR if build == "standalone" else dest


def ensure(dest: Path | None = None, log=print, stale_ok: bool = False,
           rebuild: bool = False, build: str = "pythonfmu") -> dict[str, Path]:
    """Paths of RailCart.fmu and MotorCharacteristic.fmu of a build ("pythonfmu": in dest,
    "standalone": in dest/standalone), built into dest when missing, out of date (unless
    stale_ok) or rebuild is asked for."""
    from railcart.fmi import builder

    dest = Path(dest) if dest else default_dir()
    paths = {m: folder_of(dest, build) / f"{m}.fmu" for m in MODELS}
    missing = [f"{p} does not exist" for p in paths.values() if not p.is_file()]
    old = [] if stale_ok else [r for m, p in paths.items() if (r := stale(p, m))]
    reasons = missing + old
    if rebuild or reasons:
        log(f"building the FMUs into {dest} ({reasons[0] if reasons else 'rebuild requested'})")
        builder.build_all(dest, log=log)
        if build == "standalone" and not all(p.is_file() for p in paths.values()):
            raise FileNotFoundError(f"no standalone FMUs in {paths['RailCart'].parent}: the build above "
                                    "says why")
    return paths


#: the most FMU warnings a run's notes repeat (the rest counted)
MAX_WARNINGS = 5


def fmu_warnings(log) -> list[str]:
    """Notes of the fmi2Warning messages in a run's log (LogRecords), each text once, at most
    MAX_WARNINGS and a count of the rest: e.g. a RailCart.fmu built without a C compiler
    integrating with scipy's Radau, an input outside its range."""
    texts = list(dict.fromkeys(f"FMU warning: [{r.instance}] {r.message}"
                               for r in log if r.status == WARNING))
    if len(texts) > MAX_WARNINGS:
        texts = [*texts[:MAX_WARNINGS], f"and {len(texts) - MAX_WARNINGS} more FMU warnings "
                                        "(--fmi-logging shows every message)"]
    return texts


def fmu_paths(fmu_dir: str | Path | None = None, build: bool = True,
              fmus: str = "pythonfmu") -> dict[str, Path]:
    """The FMUs of a build (fmus) in fmu_dir (default build/ of the checkout); built there when
    missing and build."""
    if build:
        return ensure(Path(fmu_dir) if fmu_dir else None, log=lambda *a: None, stale_ok=True, build=fmus)
    folder = folder_of(Path(fmu_dir) if fmu_dir else default_dir(), fmus)
    return {m: folder / f"{m}.fmu" for m in MODELS}
