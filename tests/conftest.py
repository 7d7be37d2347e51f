"""Shared fixtures and the FMU test harness: the FMUs are built as a user builds them, once per
state of the sources (kept in the user's cache folder, fmu_cache); ``Fmu``/``Log`` drive an
extracted FMU through
fmpy's low-level API."""

import importlib.util
import os
import stat
import subprocess
import sys
import tempfile
from ctypes import byref
from pathlib import Path

import pytest
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import (
    FMU2Slave,
    calloc,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
    free,
)
from fmpy.logging import addLoggerProxy

from railcart.fmi import builder
from railcart.runtime import register_python
from railcart.runtime.status import DISCARD, ERROR, FATAL, OK, WARNING  # noqa: F401 (for the tests)

#: the suite starts hundreds of Python processes on this checkout's modules: let them keep their
#: bytecode (a machine may set PYTHONDONTWRITEBYTECODE; each process then compiled every module anew)
sys.dont_write_bytecode = False
os.environ.pop("PYTHONDONTWRITEBYTECODE", None)

HERE = Path(__file__).resolve().parent
CROSSCHECK = HERE.parent / "crosscheck"
if str(CROSSCHECK) not in sys.path:  # the host scripts' modules (host_files), as the scripts see them
    sys.path.insert(0, str(CROSSCHECK))
#: the session's user configuration folder: ``fmu_dir`` registers the test environment's Python there
#: (railcart.runtime.register_python; building registers nothing), never in the user's own ~/.config/railcart
RUNTIME_CONFIG = Path(tempfile.mkdtemp(prefix="railcart_test_config_"))
os.environ["XDG_CONFIG_HOME"] = str(RUNTIME_CONFIG)
#: what a native host may see: nothing of ours (no PYTHONPATH, PYTHONHOME, LD_*), only where the user's
#: configuration is
CLEAN_ENV = {"PATH": "/usr/bin:/bin", "LANG": "C.UTF-8", "XDG_CONFIG_HOME": str(RUNTIME_CONFIG)}


#: end-to-end tests marked ``slow`` here (so that ``-m "not slow"`` stays under a minute), each with
#: the quick test of the same behaviour; an id without [...] takes every parametrization
SLOW = {
    "test_standalone.py::test_a_missing_cross_compiler_leaves_its_folder_out_and_says_so":
        "builds the standalone FMUs again; quick: test_without_a_c_compiler_no_standalone_fmu_is_written_"
        "and_the_last_line_says_so",
    "test_standalone.py::test_the_recorded_run_on_every_platform_with_nothing_of_python[aarch64-linux]":
        "qemu; quick: [linux64]",
    "test_fmi_host.py::test_host_and_ccounter_compile_without_warnings[win64]": "mingw; quick: [linux64]",
    "test_fmi_host.py::test_host_and_ccounter_compile_without_warnings[aarch64-linux]":
        "cross gcc; quick: [linux64]",
    "test_fmi_host.py::test_host_drives_ccounter[aarch64-linux]": "qemu; quick: [linux64]",
    "test_fmi_host.py::test_host_reports_failures_instead_of_crashing[aarch64-linux]":
        "qemu; quick: [linux64]",
    "test_motor_setup.py::test_builds_without_warnings_as_files_and_as_one_translation_unit"
    "[x86_64-w64-mingw32-gcc]": "mingw; quick: [gcc]",
    "test_motor_setup.py::test_builds_without_warnings_as_files_and_as_one_translation_unit"
    "[aarch64-linux-gnu-gcc]": "cross gcc; quick: [gcc]",
    "test_runopts.py::test_a_study_records_a_run_past_its_timeout_as_failed_and_goes_on":
        "a Dask study and a minute of scipy cut by --timeout; quick: test_a_slow_run_is_stopped_by_its_"
        "timeout_with_the_rows_so_far_and_exit_124",
    "test_runopts.py::test_without_a_c_compiler_the_build_says_each_reason_once_and_names_the_slow_fmu_last":
        "a whole build without gcc; quick: test_standalone's test_without_a_c_compiler_no_standalone_fmu_"
        "is_written_and_the_last_line_says_so",
    "test_motor.py::test_w_over_its_range_and_beyond_on_both_paths":
        "every preset on both paths; quick: test_hardening's test_the_hot_path_gives_the_python_paths_"
        "numbers_without_entering_python, test_motor_native's test_the_ends_of_the_range_of_w_are_evaluated",
    "test_study_rerun.py::test_every_row_has_a_simulate_line_that_gives_its_figures_and_run_n_reruns_it":
        "Dask studies and reruns; quick: test_a_rerun_whose_figures_differ_from_the_record_is_an_error",
    "test_study_rerun.py::test_runs_parquet_and_the_plots_carry_units":
        "a Dask study and its plots; quick: test_a_rerun_whose_figures_differ_from_the_record_is_an_error",
    "test_study_rerun.py::test_an_ssp_as_the_base_of_a_study":
        "a Dask study on the SSP's FMUs; quick: test_a_rerun_whose_figures_differ_from_the_record_is_an_"
        "error",
    "test_study_cluster.py::test_the_machines_ceiling_runs_the_same_runs_in_plain_processes":
        "runs in plain processes; quick: test_the_bench_judges_the_speed_up_on_the_64_run_study_only",
    "test_motor_native.py::test_permuted_python_layout_is_refused_at_load":
        "compiles the library anew; quick: test_permuted_c_layout_of_the_same_length_is_refused",
    "test_motor_native.py::test_build_into_puts_the_named_library_in_the_folder":
        "compiles the library anew; quick: the fmu_dir build calls build_into for every FMU",
    "test_optimize.py::test_nsga2_recovers_the_front_of_zdt1":
        "1600 evaluations; quick: test_a_robust_optimization_minimizes_the_worst_case_or_the_mean (320)",
    "test_results.py::test_solver_4_runs_without_scipy_and_a_scipy_solver_says_what_is_missing":
        "runs in processes without scipy and a fresh native cache",
    "test_vfd.py::test_the_hot_path_and_the_python_path_of_the_pythonfmu_build_give_the_same_rows[vf]":
        "two 8 s runs in processes; quick: [converter]",
    "test_runopts.py::test_the_timeout_of_the_python_stream_terminates_and_frees_every_fmu":
        "waits out a 4 s --timeout; quick: test_a_slow_run_is_stopped_by_its_timeout_with_the_rows_so_far_"
        "and_exit_124 (the same watch on the C stream)",
    "test_files.py::test_an_unreachable_scheduler_fails_fast_with_one_line[silent]":
        "waits out the connect timeout; quick: [refused], [another server]",
    "test_runopts.py::test_fmi_logging_of_a_normal_run_by_category[pythonfmu]": "quick: [standalone]",
}


@pytest.hookimpl(tryfirst=True)  # before -m selects by the markers
def pytest_collection_modifyitems(config, items):
    """The tests of SLOW marked ``slow`` (a name its file lacks is an error); tests marked ``first``
    run first (a stable sort: the others keep their order)."""
    modules = {}
    for item in items:
        name = item.nodeid.split("/")[-1]
        modules[name.split("::")[0]] = getattr(item, "module", None)
        if name in SLOW or name.split("[")[0] in SLOW:
            item.add_marker(pytest.mark.slow)
    stale = [k for k in SLOW if k.split("::")[0] in modules
             and not hasattr(modules[k.split("::")[0]], k.split("::")[1].split("[")[0])]
    if stale:
        raise pytest.UsageError(f"tests/conftest.py SLOW names tests that are not there: {', '.join(stale)}")
    items.sort(key=lambda item: item.get_closest_marker("first") is None)


#: the built FMUs are kept in fmu_cache(), one build per source state (FMU_KEY)
def fmu_cache() -> Path:
    """Where this checkout's built FMUs are kept between runs: the user's cache folder (never under
    the checkout, so that paths in the runs' output stay as a user's FMUs outside it would be),
    one folder per checkout, made for the user alone."""
    import hashlib

    base = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    folder = base / "railcart-tests" / hashlib.sha256(str(HERE.parent.resolve()).encode()).hexdigest()[:12]
    folder.mkdir(parents=True, exist_ok=True, mode=0o700)
    return folder


def fmu_key() -> str:
    """What the built FMUs depend on: every source file of src/railcart and fmu_src/ (names and
    contents), the Python and the compiler settings ($CC, $RAILCART_*)."""
    import hashlib

    digest = hashlib.sha256(sys.version.encode())
    root = HERE.parent
    for folder in (root / "src" / "railcart", root / "fmu_src"):
        for f in sorted(folder.rglob("*")):
            if f.is_file() and "__pycache__" not in f.parts and f.suffix not in (".pyc", ".so", ".dll"):
                digest.update(f.relative_to(root).as_posix().encode() + b"\0" + f.read_bytes())
    for k in sorted(k for k in os.environ if k == "CC" or k.startswith("RAILCART_")):
        digest.update(f"{k}={os.environ[k]}".encode())
    return digest.hexdigest()[:16]


FMU_KEY = fmu_key()  # at the start: every xdist worker sees the same sources


def pytest_sessionfinish(session):
    """The cached FMUs of other sources go (by the controller, when no test runs)."""
    import shutil

    if os.environ.get("PYTEST_XDIST_WORKER"):
        return
    cache = fmu_cache()
    for old in cache.iterdir():
        if old.is_dir() and old.name != FMU_KEY:
            shutil.rmtree(old)
        elif old.suffix == ".built" and old.stem != FMU_KEY:
            old.unlink()


@pytest.fixture(scope="session")
def fmu_dir(request, tmp_path_factory) -> Path:
    """Folder with every FMU of fmu_src/ built by the project's builder, kept in fmu_cache()
    for the sources they were built from (fmu_key): the first run builds them (pytest -n: one
    worker, the others wait), later runs on the same sources reuse them."""
    import fcntl
    import shutil

    cache = fmu_cache()
    dest = cache / FMU_KEY
    done = dest.with_name(dest.name + ".built")
    with open(cache / ".lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if not done.is_file():
            shutil.rmtree(dest, ignore_errors=True)  # a build cut short
            dest.mkdir()
            builder.build_all(dest, log=lambda *a: None)
            done.write_text("")
    register_python.register()  # as a user does once (railcart register-python): the native hosts' Python
    return dest


@pytest.fixture(scope="session")
def railcart_fmu(fmu_dir) -> Path:
    return fmu_dir / "RailCart.fmu"


@pytest.fixture(scope="session")
def fmi_hosts(tmp_path_factory):
    """The portable FMI host on linux64, win64 (wine), aarch64-linux (qemu): tests/fmi_host.py."""
    from fmi_host import Hosts

    return Hosts.for_session(tmp_path_factory)


# ---- hosts: present, or a failure that says what to install (never a skip) ----------------------
def require_module(name: str, install: str) -> None:
    if importlib.util.find_spec(name) is None:
        pytest.fail(f"{name} is not installed: {install}")


def ecos_binary() -> Path:
    """ecospy's ecos, made executable as CI does (pip installs it without the run bit)."""
    require_module("ecospy", "pip install ecospy (and apt-get install -y libtbb12)")
    import ecospy

    exe = Path(ecospy.__file__).parent / "binaries" / "ecos"
    if not exe.is_file():
        pytest.fail(f"ecospy has no bundled ecos binary at {exe}")
    for binary in (exe, exe.with_name("proxyfmu")):
        if binary.is_file() and not os.access(binary, os.X_OK):
            binary.chmod(binary.stat().st_mode | stat.S_IXUSR | stat.S_IXGRP | stat.S_IXOTH)
    ldd = subprocess.run(["ldd", str(exe)], capture_output=True, text=True).stdout
    missing = [line.split()[0] for line in ldd.splitlines() if "not found" in line]
    if missing:
        pytest.fail(f"ecos needs {', '.join(missing)}: apt-get update && apt-get install -y libtbb12")
    return exe


# ---- other Pythons: venvs kept in pytest's cache ------------------------------------------------
DEBIAN_PYTHON = Path("/usr/bin/python3.11")
DEBIAN_VENV = "railcart-debian-python311-venv"  # its venv in pytest's cache
#: what the FMUs need in a Python host, and fmpy to host them (scipy: the reference solvers)
HOST_PACKAGES = ("fmpy", "numpy", "scipy")
VENV_TIMEOUT = 900  # s for pip in one venv


def cached_venv(config, base: Path, name: str, packages=HOST_PACKAGES, optional=("scipy",),
                probe_modules=("fmpy", "numpy")) -> Path:
    """The python of a venv of `base` with `packages`, kept in pytest's cache as `name` (made once;
    pytest -n: one worker makes it, the others wait). `optional` packages are left out where pip
    cannot install them (a minor without wheels); a venv whose probe_modules do not import is made
    anew. A failure says what to install."""
    import fcntl
    import shutil

    if not base.is_file():
        pytest.fail(f"{base} not found")
    venv = Path(config.cache.mkdir(name))
    with open(venv.with_name(venv.name + ".lock"), "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        py = venv / "bin" / "python"
        probe = f"import {', '.join(probe_modules)}"
        if py.exists() and subprocess.run([str(py), "-c", probe], capture_output=True).returncode == 0:
            return py
        shutil.rmtree(venv, ignore_errors=True)
        res = subprocess.run([str(base), "-m", "venv", str(venv)], capture_output=True, text=True)
        if res.returncode != 0:
            pytest.fail(f"{base} -m venv failed ({res.stderr.strip()[-500:]})"
                        + (": apt-get install -y python3.11-venv" if base == DEBIAN_PYTHON else ""))
        required = [p for p in packages if p not in optional]
        for attempt in (list(packages), required):
            res = subprocess.run([str(py), "-m", "pip", "install", "-q", *attempt], capture_output=True,
                                 text=True, timeout=VENV_TIMEOUT)
            if res.returncode == 0 or attempt == required:
                break
        if res.returncode != 0:
            pytest.fail(f"pip install {' '.join(required)} into {venv} failed:\n{res.stderr[-2000:]}")
        return py


@pytest.fixture(scope="session")
def debian_python(request) -> Path:
    """A venv of Debian's /usr/bin/python3.11 with fmpy, numpy, scipy (every package: Debian's python
    is always tested), kept in pytest's cache."""
    if not DEBIAN_PYTHON.is_file():
        pytest.fail(f"{DEBIAN_PYTHON} not found: apt-get install -y python3.11 python3.11-venv")
    return cached_venv(request.config, DEBIAN_PYTHON, DEBIAN_VENV, optional=(),
                       probe_modules=("fmpy", "numpy", "scipy", "lxml"))


# ---- the FMU harness: an extracted FMU through fmpy's low-level API ---------------------------
class Log:
    """fmpy callbacks that collect (status, category, message); formatted by fmpy's proxy."""

    def __init__(self):
        self.records: list[tuple[int, str, str]] = []

        def logger(env, name, status, category, message):
            self.records.append((status, (category or b"").decode(), message.decode()))

        self._fn = fmi2CallbackLoggerTYPE(logger)
        self.callbacks = fmi2CallbackFunctions()
        self.callbacks.logger = self._fn
        self.callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        self.callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        addLoggerProxy(byref(self.callbacks))  # as fmpy does: formats the variadic message

    def text(self, min_status: int = OK) -> str:
        return "\n".join(m for s, _, m in self.records if s >= min_status)

    def clear(self):
        self.records.clear()


class Fmu:
    """An extracted FMU (into where, else a new temporary folder) and its value references."""

    def __init__(self, path: Path, where: Path | None = None):
        self.path = path
        self.md = read_model_description(str(path))
        self.dir = extract(str(path), unzipdir=None if where is None else str(where))
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.id = self.md.coSimulation.modelIdentifier

    def slave(self, log: Log, name: str = "inst", logging_on: bool = False) -> FMU2Slave:
        s = FMU2Slave(guid=self.md.guid, unzipDirectory=self.dir, modelIdentifier=self.id, instanceName=name)
        s.instantiate(callbacks=log.callbacks, loggingOn=logging_on)
        return s

    def initialized(self, log: Log, name: str = "inst", params: dict | None = None) -> FMU2Slave:
        s = self.slave(log, name)
        s.setupExperiment(startTime=0.0)
        s.enterInitializationMode()
        for k, v in (params or {}).items():
            s.setReal([self.vr[k]], [v])
        s.exitInitializationMode()
        return s


def status_of(call, *args) -> int:
    """The FMI status of a call through fmpy (which raises for error and worse)."""
    try:
        call(*args)
    except FMICallException as exc:
        return exc.status
    return OK


class Run:
    """An instantiated FMU, its variables by name, its log kept: the harness of the FMU tests.

    start: values set in initialization mode (by type: str, int/bool for Integer/Boolean
    variables, float); initialize: also exit initialization mode (else it stays in it).
    """

    def __init__(self, path: Path, where: Path | None = None, name: str = "run", start: dict | None = None,
                 tolerance: float | None = None, initialize: bool = True, logging_on: bool = False):
        self.fmu = Fmu(Path(path), where)
        self.md, self.vr = self.fmu.md, self.fmu.vr
        self.types = {v.name: v.type for v in self.md.modelVariables}
        self.log = Log()
        self.slave = self.fmu.slave(self.log, name, logging_on=logging_on)
        self.slave.setupExperiment(tolerance=tolerance, startTime=0.0)
        self.slave.enterInitializationMode()
        for k, v in (start or {}).items():
            self.set(k, v)
        if initialize:
            self.slave.exitInitializationMode()
        self.t = 0.0

    def set(self, name: str, value) -> None:
        typ, vr = self.types[name], [self.vr[name]]
        if typ == "Boolean":
            self.slave.setBoolean(vr, [bool(value)])
        elif typ in ("Integer", "Enumeration"):
            self.slave.setInteger(vr, [int(value)])
        elif typ == "String":
            self.slave.setString(vr, [str(value)])
        else:
            self.slave.setReal(vr, [float(value)])

    def get(self, *names: str) -> list[float]:
        return self.slave.getReal([self.vr[n] for n in names])

    def step(self, h: float) -> None:
        self.slave.doStep(self.t, h)
        self.t += h

    @property
    def messages(self) -> list[str]:
        return [m for _, _, m in self.log.records]

    def close(self) -> None:
        try:
            self.slave.terminate()
        except FMICallException:  # a failed instance may refuse terminate
            pass
        self.slave.freeInstance()


def random_point(rng):
    """A random model point for comparing generated code with the derivation: parameters by name
    (all of railcart.physics.generated.PARAM_NAMES), q, dq, ddq (lists of 6) and M1, M2 (N.m)."""
    from railcart.physics.generated import PARAM_NAMES

    p = {n: rng.uniform(0.5, 3.0) for n in PARAM_NAMES}
    p["R"] = rng.uniform(0.05, 0.2)
    p["L"] = rng.uniform(3.0, 8.0)
    qv = [rng.uniform(-2, 2) for _ in range(6)]
    qv[5] = rng.uniform(-1.2, 1.2)
    vv = [rng.uniform(-2, 2) for _ in range(6)]
    av = [rng.uniform(-2, 2) for _ in range(6)]
    return p, qv, vv, av, rng.uniform(-100, 100), rng.uniform(-100, 100)
