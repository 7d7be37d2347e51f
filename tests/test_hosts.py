"""Every FMI host this machine installs, on the cross-check cases of crosscheck/ (see its README).

Hosts: fmpy (API in this process, ``fmpy simulate``), libcosim (libcosimpy, through
crosscheck/run_libcosim.py), ecos (ecospy's native binary, through crosscheck/run_ecos.py,
with a clean environment), fmpy's SSP runner, and fmpy under Debian's /usr/bin/python3.11
(libpython linked statically) besides this interpreter (pyenv, libpython shared).

Cases: RailCart and MotorCharacteristic (input file, options, reference: FMI cross-check
rules) and RailCartSystem (the cart with both motors, 3 instances of 2 FMUs: railcart's
master, libcosim with OspSystemStructure.xml and with the SSP, ecos with the SSP, fmpy's
SSP runner). Each host result gets two checks (reasons and figures: docs/hosts.md):

1. tight, against the same computation by the session's reference host (fmpy's API for an
   FMU, railcart's master in Jacobi order for the system): per column
   ``|x - x_ref| <= RTOL * scale + (ECOS_ABS for ecos)``;
2. the FMI cross-check tolerance band, ``fmpy.util.validate_result`` == 0, against the
   stored reference of crosscheck/.

Hosts run in subprocesses, started together (a crash, e.g. libcosim's segfault after a
fatal FMU error, fails a test instead of killing pytest). A host that is missing fails
its tests with what to install: never a skip.
"""

from __future__ import annotations

import hashlib
import importlib.util
import json
import shutil
import subprocess
import sys
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from xml.etree import ElementTree as ET

import host_files  # crosscheck/host_files.py (conftest puts crosscheck/ on sys.path)
import numpy as np
import pytest
from conftest import CLEAN_ENV, DEBIAN_PYTHON, ecos_binary, require_module
from fmpy import read_model_description, simulate_fmu
from fmpy.util import read_csv, read_ref_opt_file, validate_result

import railcart.cosim as cosim
from railcart.fmi import ssp
from railcart.system import DEFAULT_STEP, MODELS

pytestmark = pytest.mark.slow  # end to end: whole runs in other processes and hosts

ROOT = Path(__file__).resolve().parents[1]
CC = ROOT / "crosscheck"
SYSTEM_DIR = CC / "RailCartSystem"
CASES = ("RailCart", "MotorCharacteristic")
RTOL = 1e-8  # of a column's scale: max(range, max |x|); E_residual: max |E_pot|
ECOS_ABS = 5e-7  # ecos writes every number with 6 decimals (std::to_string)
FMPY_SSP_STOP = 1.0  # s: fmpy's SSP runner has no schedule; the case's first entry after 0 is at 1 s
LIBCOSIM_SSP_STOP = 2.5
TIMEOUT = 900  # s per host run
#: left out of the tolerance band (checked tight, against max |E_pot|, by compare()): E_residual is
#: the energy balance's residual, zero but for the integrator's error (1e-6 J of 1e6 J); a band of
#: 1 % of its range tells apart integrators (RODAS4 vs Radau), not right from wrong
BAND_EXCLUDED = ("E_residual",)


def links_libpython(exe: Path) -> bool:
    out = subprocess.run(["ldd", str(exe)], capture_output=True, text=True).stdout
    return "libpython" in out


# ---- results ---------------------------------------------------------------------------------
def table(data) -> dict[str, np.ndarray]:
    """Columns as float arrays from a structured array or a cosim Result."""
    arr = data.table if hasattr(data, "table") else data
    return {n: np.asarray(arr[n], float) for n in arr.dtype.names}


def structured(cols: dict[str, np.ndarray], names=None) -> np.ndarray:
    names = list(names or cols)
    out = np.zeros(len(cols["time"]), dtype=[(n, "f8") for n in names])
    for n in names:
        out[n] = cols[n]
    return out


def scales(ref: dict[str, np.ndarray]) -> dict[str, float]:
    """Per column max(range, max |x|); E_residual, a balance of energies, gets max |E_pot|."""
    out = {n: max(float(np.ptp(x)), float(np.max(np.abs(x)))) or 1.0 for n, x in ref.items()}
    if "E_residual" in out and "E_pot" in ref:
        out["E_residual"] = float(np.max(np.abs(ref["E_pot"])))
    return out


@dataclass
class Comparison:
    host: str
    rows: int
    worst: list = field(default_factory=list)  # (deviation / tolerance, column, deviation, tolerance)

    @property
    def ok(self) -> bool:
        return bool(self.rows) and all(w[0] <= 1.0 for w in self.worst)

    def __str__(self) -> str:
        top = ", ".join(f"{c} {d:.2e} (tol {t:.1e})" for _, c, d, t in self.worst[:4])
        return f"{self.host}: {self.rows} rows; largest deviations: {top}"


def compare(host: str, res: dict, ref: dict, columns, step: float, extra_abs: float = 0.0,
            rename=lambda c: c) -> Comparison:
    """Rows matched by time on the grid of step; columns: names in ref (rename: ref -> res name)."""
    k_res = np.round(res["time"] / step)
    k_ref = np.round(ref["time"] / step)
    assert np.all(np.abs(res["time"] / step - k_res) < 1e-3), f"{host}: times off the grid of {step} s"
    common, i_res, i_ref = np.intersect1d(k_res, k_ref, return_indices=True)
    sc = scales(ref)
    cmp = Comparison(host, len(common))
    for col in columns:
        name = rename(col)
        if name not in res:
            cmp.worst.append((np.inf, f"{name} (missing)", np.nan, 0.0))
            continue
        d = float(np.max(np.abs(res[name][i_res] - ref[col][i_ref]))) if len(common) else np.nan
        tol = RTOL * sc[col] + extra_abs
        cmp.worst.append((d / tol, col, d, tol))
    cmp.worst.sort(key=lambda w: -w[0])
    return cmp


def assert_tight(cmp: Comparison) -> None:
    print(cmp)
    assert cmp.ok, str(cmp)


def assert_band(host: str, res: dict, stored: Path, columns, rename=lambda c: c) -> None:
    """FMI cross-check rule: inside fmpy's tolerance band of the stored reference."""
    ref = read_csv(str(stored))
    names = [c for c in columns if c in ref.dtype.names and c not in BAND_EXCLUDED]
    got = structured({"time": res["time"], **{c: res[rename(c)] for c in names}}, ["time", *names])
    rel_out = validate_result(got, ref)
    assert rel_out == 0, f"{host}: {rel_out:.1%} of the samples of a signal are outside the band of {stored}"


# ---- the session's FMUs, SSP and the shipped layout ---------------------------------------------
@pytest.fixture(scope="module")
def layout(fmu_dir, tmp_path_factory) -> Path:
    """A copy of crosscheck/ next to build/ (the session's FMUs and SSP): the shipped
    OspSystemStructure.xml refers to ../../build/."""
    base = tmp_path_factory.mktemp("layout")
    shutil.copytree(CC, base / "crosscheck", ignore=shutil.ignore_patterns("__pycache__"))
    (base / "build").mkdir()
    for f in [*fmu_dir.glob("*.fmu"), *fmu_dir.glob("*.ssp")]:
        shutil.copy2(f, base / "build" / f.name)
    (base / "out").mkdir()
    return base


def options(case: str) -> dict:
    opt = read_ref_opt_file(str(CC / case / f"{case}_ref.opt"))
    return {k: float(v) for k, v in opt.items()}


def case_columns(case: str) -> list[str]:
    return [n for n in read_csv(str(CC / case / f"{case}_ref.csv")).dtype.names if n != "time"]


def tolerance_settings(fmu: Path, opt: dict) -> list[str]:
    """``--set`` for hosts that pass no tolerance to fmi2SetupExperiment (libcosim, ecos)."""
    names = {v.name for v in read_model_description(str(fmu)).modelVariables}
    return [f"default_tolerance={opt['RelTol']!r}"] if "default_tolerance" in names else []


# ---- Python hosts: the same script under this interpreter and Debian's ---------------------------


def python_host_job(layout: Path, fmu_dir: Path, out: Path) -> Path:
    out.mkdir(parents=True, exist_ok=True)
    cases = []
    for case in CASES:
        opt = options(case)
        cases.append({"name": case, "fmu": str(fmu_dir / f"{case}.fmu"),
                      "input": str(CC / case / f"{case}_in.csv"), "start": opt["StartTime"],
                      "stop": opt["StopTime"], "step": opt["StepSize"], "reltol": opt["RelTol"],
                      "columns": case_columns(case)})
    archive = layout / "build" / ssp.ARCHIVE
    params = [(p.name, p.type, p.value) for p in host_files.fmpy_parameter_set(archive).parameters]
    job = {"out": str(out), "cases": cases,
           "ssp": {"path": str(archive), "stop": FMPY_SSP_STOP, "step": DEFAULT_STEP, "parameters": params}}
    (out / "job.json").write_text(json.dumps(job, indent=1))
    return out / "job.json"


# ---- the host runs, started together -----------------------------------------------------------
@dataclass
class HostRun:
    name: str
    cmd: list[str]
    cwd: Path
    output: Path
    env: dict | None = None
    proc: subprocess.Popen | None = None
    failure: str | None = None  # set when the host is missing: the run is not started
    stdout: str = ""
    stderr: str = ""
    returncode: int | None = None

    def start(self) -> HostRun:
        if self.failure is None:
            self.proc = subprocess.Popen(self.cmd, cwd=self.cwd, env=self.env, stdout=subprocess.PIPE,
                                         stderr=subprocess.PIPE, text=True)
        return self

    def wait(self) -> HostRun:
        if self.proc is not None and self.returncode is None:
            try:
                self.stdout, self.stderr = self.proc.communicate(timeout=TIMEOUT)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.stdout, self.stderr = self.proc.communicate()
                self.failure = f"timed out after {TIMEOUT} s"
            self.returncode = self.proc.returncode
        return self

    def check(self) -> Path:
        """The output file of a run that succeeded; otherwise the test fails with the run's output."""
        self.wait()
        if self.failure:
            pytest.fail(f"{self.name}: {self.failure}")
        tail = f"\n$ {' '.join(self.cmd)}\n{self.stdout[-3000:]}\n{self.stderr[-3000:]}"
        if self.returncode != 0:
            pytest.fail(f"{self.name} exited with {self.returncode}{tail}")
        if not self.output.is_file():
            pytest.fail(f"{self.name} wrote no {self.output}{tail}")
        return self.output

    def result(self) -> dict[str, np.ndarray]:
        return table(read_csv(str(self.check())))


def _missing(check) -> str | None:
    try:
        check()
    except pytest.fail.Exception as exc:
        return str(exc)
    return None


@pytest.fixture(scope="module")
def runs(layout, fmu_dir) -> dict[str, HostRun]:
    """Every subprocess host run of this module, started at once (2 FMUs of this project,
    3 instances in the system runs)."""
    py, out = sys.executable, layout / "out"
    libcosim = str(CC / "run_libcosim.py")
    ecos = str(CC / "run_ecos.py")
    no_libcosim = _missing(lambda: require_module("libcosimpy", "pip install libcosimpy"))
    no_ecos = _missing(ecos_binary)
    fmpy_cli = Path(sys.executable).with_name("fmpy")
    system = layout / "crosscheck" / "RailCartSystem"
    archive = layout / "build" / ssp.ARCHIVE
    stop = cosim.load(SYSTEM_DIR / "RailCartSystem.toml").stop_time
    r: dict[str, HostRun] = {}
    for case in CASES:
        opt, fmu = options(case), layout / "build" / f"{case}.fmu"
        inp = CC / case / f"{case}_in.csv"
        r[f"fmpy-cli/{case}"] = HostRun(
            f"fmpy simulate {case}", [str(fmpy_cli), "simulate", str(fmu), "--input-file", str(inp),
                                      "--start-time", repr(opt["StartTime"]),
                                      "--stop-time", repr(opt["StopTime"]),
                                      "--output-interval", repr(opt["StepSize"]),
                                      "--relative-tolerance", repr(opt["RelTol"]),
                                      "--output-file", str(out / f"{case}_fmpy_cli.csv"),
                                      "--output-variables", *case_columns(case)],
            layout, out / f"{case}_fmpy_cli.csv")
        sets = [a for s in tolerance_settings(fmu, opt) for a in ("--set", s)]
        r[f"libcosim/{case}"] = HostRun(
            f"libcosim {case}", [py, libcosim, "fmu", str(fmu), "--input", str(inp),
                                 "--options", str(CC / case / f"{case}_ref.opt"), *sets,
                                 "--output", str(out / f"{case}_libcosim.csv")],
            layout, out / f"{case}_libcosim.csv", failure=no_libcosim)
        r[f"ecos/{case}"] = HostRun(
            f"ecos {case}", [py, ecos, "fmu", str(fmu), "--input", str(inp),
                             "--options", str(CC / case / f"{case}_ref.opt"), *sets,
                             "--work", str(out / f"ecos_{case}"), "--output", str(out / f"{case}_ecos.csv")],
            layout, out / f"{case}_ecos.csv", env={**CLEAN_ENV, "HOME": str(out)}, failure=no_ecos)
    r["libcosim/osp"] = HostRun(
        "libcosim OspSystemStructure.xml", [py, libcosim, "system", str(system / "OspSystemStructure.xml"),
                                            "--scenario", str(system / "libcosim_scenario.json"),
                                            "--stop-time", repr(stop), "--every", "10",
                                            "--output", str(out / "RailCartSystem_libcosim_osp.csv")],
        layout, out / "RailCartSystem_libcosim_osp.csv", failure=no_libcosim)
    r["libcosim/ssp"] = HostRun(
        "libcosim RailCartSystem.ssp", [py, libcosim, "system", str(archive),
                                        "--scenario", str(system / "libcosim_scenario.json"),
                                        "--stop-time", repr(LIBCOSIM_SSP_STOP), "--every", "10",
                                        "--output", str(out / "RailCartSystem_libcosim_ssp.csv")],
        layout, out / "RailCartSystem_libcosim_ssp.csv", failure=no_libcosim)
    r["ecos/ssp"] = HostRun(
        "ecos RailCartSystem.ssp", [py, ecos, "system", str(archive), "--parameter-set", ssp.PARAMETER_SET,
                                    "--scenario", str(system / "ecos_scenario.xml"),
                                    "--csv-config", str(system / "ecos_csv.xml"),
                                    "--stop-time", repr(stop), "--step", repr(DEFAULT_STEP),
                                    "--work", str(out / "ecos_system"),
                                    "--output", str(out / "RailCartSystem_ecos.csv")],
        layout, out / "RailCartSystem_ecos.csv", env={**CLEAN_ENV, "HOME": str(out)}, failure=no_ecos)
    r["python/pyenv"] = python_run(layout, fmu_dir, Path(sys.executable), "pyenv")
    for run in r.values():
        run.start()
    yield r
    _stop(r.values())


def python_run(layout: Path, fmu_dir: Path, interpreter: Path, label: str) -> HostRun:
    job = python_host_job(layout, fmu_dir, layout / "out" / label)
    return HostRun(f"fmpy under {interpreter}", [str(interpreter), str(CC / "run_fmpy.py"), str(job)],
               layout, job.parent / "process.json")


def _stop(runs) -> None:
    for run in runs:
        if run.proc is not None and run.returncode is None:
            run.proc.kill()
            run.proc.communicate()


@pytest.fixture(scope="module")
def debian_run(layout, fmu_dir, debian_python, runs) -> HostRun:
    """The Python host script under Debian's python (after the other hosts were started)."""
    run = python_run(layout, fmu_dir, debian_python, "debian").start()
    yield run
    _stop([run])


def python_output(run: HostRun, name: str) -> dict[str, np.ndarray]:
    return table(read_csv(str(run.check().parent / name)))


# ---- the session's reference computations (in this process) -------------------------------------
@pytest.fixture(scope="module")
def fmpy_api(fmu_dir, runs) -> dict[str, dict[str, np.ndarray]]:
    """fmpy's API in this process (pyenv Python, libpython shared): the tight reference per case."""
    out = {}
    for case in CASES:
        opt = options(case)
        res = simulate_fmu(str(fmu_dir / f"{case}.fmu"), start_time=opt["StartTime"],
                           stop_time=opt["StopTime"], output_interval=opt["StepSize"],
                           relative_tolerance=opt["RelTol"],
                           input=read_csv(str(CC / case / f"{case}_in.csv")), output=case_columns(case))
        out[case] = table(res)
    return out


@pytest.fixture(scope="module")
def system_scenario():
    return cosim.load(SYSTEM_DIR / "RailCartSystem.toml")


@pytest.fixture(scope="module")
def master(system_scenario, fmu_dir, runs) -> dict[str, dict[str, np.ndarray]]:
    """railcart's master (fmpy inside): Jacobi, Gauss-Seidel, and Jacobi with fmpy's SSP start.

    ``runs`` first: the hosts compute in their subprocesses meanwhile."""
    out = {}
    for alg in ("jacobi", "gauss-seidel"):
        out[alg] = table(cosim.run(system_scenario, algorithm=alg, fmu_dir=fmu_dir, build=False)
                         .raise_for_status())
    # fmpy's SSP runner starts every connector at 0.0: the cart holds M1 = M2 = 0 in the first step
    quirk = cosim.run(system_scenario, algorithm="jacobi", fmu_dir=fmu_dir, build=False,
                      stop_time=FMPY_SSP_STOP,
                      override=lambda t, s: {"M1": 0.0, "M2": 0.0} if t == 0.0 else None)
    out["fmpy-ssp-start"] = table(quirk.raise_for_status())
    return out


@pytest.fixture(scope="module")
def cart_outputs(fmu_dir) -> list[str]:
    return [v.name for v in read_model_description(str(fmu_dir / "RailCart.fmu")).modelVariables
            if v.causality == "output"]


@pytest.fixture(scope="module")
def motor_outputs(fmu_dir) -> list[str]:
    names = [v.name for v in read_model_description(str(fmu_dir / "MotorCharacteristic.fmu")).modelVariables
             if v.causality == "output"]
    return [f"{role}.{n}" for role in ("travel", "hoist") for n in names]


# ---- the shipped files ---------------------------------------------------------------------------
def _regenerate_module():
    spec = importlib.util.spec_from_file_location("crosscheck_regenerate", CC / "regenerate.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_shipped_host_files_are_generated_from_the_code(fmu_dir):
    for path, data in _regenerate_module().host_files(fmu_dir).items():
        assert path.read_bytes() == data, f"{path} is out of date: python crosscheck/regenerate.py"


def test_build_writes_the_ssp_archive(fmu_dir):
    archive = fmu_dir / ssp.ARCHIVE
    assert archive.is_file(), "builder.build_all must write RailCartSystem.ssp"
    from fmpy.ssp.ssd import find_components, read_ssd, read_ssv

    ssd = read_ssd(str(archive))  # validates SystemStructure.ssd against the SSP 1.0 schema
    with zipfile.ZipFile(archive) as z:
        names = set(z.namelist())
        for model in MODELS:  # the FMUs of the same build, byte for byte
            digest = hashlib.sha1(z.read(f"resources/{model}.fmu")).hexdigest()
            assert digest == hashlib.sha1((fmu_dir / f"{model}.fmu").read_bytes()).hexdigest()
    assert {"SystemStructure.ssd", "resources/cart.ssv", "resources/travel.ssv",
            "resources/hoist.ssv"} <= names
    comps = {c.name: c for c in find_components(ssd.system)}
    assert list(comps) == ["cart", "travel", "hoist"]
    assert {(a.parent.name, a.name, b.parent.name, b.name) for a, b in _connections(ssd)} == {
        ("cart", "dq[1]", "travel", "w"), ("travel", "M", "cart", "M1"),
        ("cart", "dq[5]", "hoist", "w"), ("hoist", "M", "cart", "M2")}
    root = zipfile.ZipFile(archive).read("SystemStructure.ssd").decode()
    assert root.count('<ssc:Real unit="') == root.count("<ssc:Real"), "every Real connector has a unit"
    assert 'baseStepSize="0.001"' in root
    from railcart.physics import motor
    from railcart.physics import parameters as par

    values = {}
    for name in comps:
        pset = read_ssv(str(archive), resource=f"resources/{name}.ssv")  # validates against the schema
        assert pset.name == ssp.PARAMETER_SET
        values[name] = {p.name: p.value for p in pset.parameters}
    for name, value in par.DEFAULTS.items():
        assert float(values["cart"][name]) == value, name
    for role in ("travel", "hoist"):
        preset = motor.PRESETS[f"{role}_kloss"].values
        assert preset["characteristic"] != motor.TABLE and "table" not in values[role], \
            "a String the characteristic does not use stays out (OMSimulator reads no ssv:String)"
        for name, value in preset.items():
            if name != "table":
                assert values[role][name] == ssp.Value(
                    name, "Integer" if isinstance(value, int) else "Real", value).literal(), (role, name)
        assert values[role]["direction"] == "1"
    assert values["cart"]["M1st"] == values["cart"]["M2st"] == "0.0"
    with zipfile.ZipFile(archive) as z:
        assert not any(b"<ssv:String" in z.read(n) for n in names if n.endswith(".ssv"))


def test_ssp_tells_omsimulator_its_system_type(fmu_dir):
    """OMSimulator takes the system type from the first ssc:Annotation of the System, of type
    org.openmodelica (without it: "[NewSystem] internal error"); the OSP annotation stays the
    DefaultExperiment's (ecos, libcosim)."""
    ns = dict(ssp.NS)
    root = ET.fromstring(zipfile.ZipFile(fmu_dir / ssp.ARCHIVE).read("SystemStructure.ssd"))
    system = root.find("ssd:System", ns)
    first = system.find("ssd:Annotations", ns).find("ssc:Annotation", ns)
    assert first.get("type") == "org.openmodelica"
    master = first.find("oms:Annotations/oms:SimulationInformation/oms:FixedStepMaster", ns)
    assert master.get("description") == "oms-ma"
    assert float(master.get("stepSize")) == DEFAULT_STEP
    tol = next(v.start for v in read_model_description(str(fmu_dir / "RailCart.fmu")).modelVariables
               if v.name == "default_tolerance")
    assert float(master.get("relativeTolerance")) == float(tol), "the cart's tolerance, as in the other hosts"
    osp = root.find("ssd:DefaultExperiment/ssd:Annotations/ssc:Annotation", ns)
    assert osp.get("type") == "com.opensimulationplatform"


def _connections(ssd):
    from fmpy.ssp.ssd import get_connections

    return get_connections(ssd.system)


# ---- one FMU: fmpy API and CLI, libcosim, ecos, both Pythons --------------------------------------
@pytest.mark.parametrize("case", CASES)
def test_fmpy_api_matches_the_stored_reference(case, fmpy_api):
    assert_band("fmpy API", fmpy_api[case], CC / case / f"{case}_ref.csv", case_columns(case))


@pytest.mark.parametrize("case", CASES)
@pytest.mark.parametrize("host", ["fmpy-cli", "libcosim", "ecos"])
def test_fmu_in_host(case, host, runs, fmpy_api):
    res = runs[f"{host}/{case}"].result()
    opt = options(case)
    cols = case_columns(case)
    assert res["time"][-1] == pytest.approx(opt["StopTime"]), f"{host} did not reach the stop time"
    assert_tight(compare(f"{host} {case}", res, fmpy_api[case], cols, opt["StepSize"],
                         ECOS_ABS if host == "ecos" else 0.0))
    assert_band(host, res, CC / case / f"{case}_ref.csv", cols)


@pytest.fixture
def python_host(request, runs):
    """The Python host run of the test's label: this interpreter (pyenv) or Debian's."""
    label = request.param
    return runs["python/pyenv"] if label == "pyenv" else request.getfixturevalue("debian_run")


@pytest.mark.parametrize("python_host", ["pyenv", "debian"], indirect=True)
@pytest.mark.parametrize("case", CASES)
def test_fmu_in_python(case, python_host, fmpy_api):
    res = python_output(python_host, f"{case}.csv")
    assert_tight(compare(f"{python_host.name} {case}", res, fmpy_api[case], case_columns(case),
                         options(case)["StepSize"]))


@pytest.mark.parametrize("python_host", ["pyenv", "debian"], indirect=True)
def test_python_host_runs_the_fmus_in_its_own_interpreter(python_host):
    """Debian's python links libpython statically, pyenv's dynamically; in both the FMUs use the
    host's interpreter: no second libpython is loaded."""
    info = json.loads(python_host.check().read_text())
    exe = Path(python_host.cmd[0])
    if exe.parent.parent.name.startswith("railcart-debian"):
        assert not links_libpython(DEBIAN_PYTHON), f"{DEBIAN_PYTHON} links libpython: not the static case"
        assert info["version"].startswith("3.11")
        assert info["libpython"] == [], f"an FMU loaded a Python runtime into {exe}: {info['libpython']}"
    else:
        assert links_libpython(Path(sys.executable).resolve()), f"{sys.executable} does not link libpython"
        assert len(info["libpython"]) == 1, f"more than one libpython in {exe}: {info['libpython']}"


# ---- the cart system --------------------------------------------------------------------------------
def test_master_matches_the_stored_system_reference(master, cart_outputs):
    assert_band("master jacobi", master["jacobi"], SYSTEM_DIR / "RailCartSystem_ref.csv", cart_outputs)
    assert_band("master gauss-seidel", master["gauss-seidel"], SYSTEM_DIR / "RailCartSystem_gs.csv",
                cart_outputs)


@pytest.mark.parametrize("host", ["libcosim/osp", "libcosim/ssp"])
def test_system_in_libcosim(host, runs, master, cart_outputs, motor_outputs):
    """Jacobi like the master: every output of the three instances agrees (libcosim records an
    input as held over the step that ended, the master the value set for the next: inputs
    are not compared)."""
    res = runs[host].result()
    ref = master["jacobi"]
    cols = cart_outputs + motor_outputs
    rename = {c: (c if c in motor_outputs else f"cart.{c}") for c in cols}
    assert res["time"][-1] == pytest.approx(LIBCOSIM_SSP_STOP if host == "libcosim/ssp" else ref["time"][-1])
    assert_tight(compare(host, res, ref, cols, DEFAULT_STEP, rename=rename.get))
    assert_band(host, res, SYSTEM_DIR / "RailCartSystem_ref.csv", cart_outputs, rename=rename.get)


def test_system_in_ecos(runs, master, cart_outputs):
    """ecos records inputs after the exchange, as the master does, but reads the motors' outputs
    again after setting their new input: cart outputs and the exchanged values are compared."""
    res = runs["ecos/ssp"].result()
    ref = master["jacobi"]
    cols = cart_outputs + ["M1", "M2", "travel.w", "hoist.w"]
    rename = {c: (c if "." in c else f"cart.{c}") for c in cols}
    assert res["time"][-1] == pytest.approx(ref["time"][-1])
    assert_tight(compare("ecos", res, ref, cols, DEFAULT_STEP, ECOS_ABS, rename=rename.get))
    assert_band("ecos", res, SYSTEM_DIR / "RailCartSystem_ref.csv", cart_outputs, rename=rename.get)


@pytest.mark.parametrize("python_host", ["pyenv", "debian"], indirect=True)
def test_system_in_fmpy_ssp_runner(python_host, master, cart_outputs):
    """fmpy's SSP runner: Jacobi; its rows are labelled with the start of the step whose end they
    hold, and it starts every connector at 0.0 (the cart holds M1 = M2 = 0 over the first step):
    compared with the master started the same way; the start's effect is checked separately."""
    res = python_output(python_host, "RailCartSystem_fmpy_ssp.csv")
    res["time"] = res["time"] + DEFAULT_STEP
    ref = master["fmpy-ssp-start"]
    cols = cart_outputs + ["M1", "M2", "travel.w", "hoist.w", "travel.M", "hoist.M"]
    rename = {c: (c if "." in c else f"cart.{c}") for c in cols}
    assert len(res["time"]) == round(FMPY_SSP_STOP / DEFAULT_STEP)
    assert_tight(compare(f"fmpy SSP ({python_host.name})", res, ref, cols, DEFAULT_STEP, rename=rename.get))
    # the start with M = 0 is why: against the master's own start the deviation is far outside the tolerance
    plain = compare("fmpy SSP vs master", res, master["jacobi"], ["dq[1]", "q[5]"], DEFAULT_STEP,
                    rename=rename.get)
    assert all(w[0] > 100 for w in plain.worst), str(plain)


def test_jacobi_and_gauss_seidel_differ_far_beyond_the_host_tolerance(master, cart_outputs):
    """The hosts are compared with the master's Jacobi order; Gauss-Seidel differs by the one-step
    delay of the motor torque (docs/hosts.md): many orders above the tolerance, a fraction of
    a percent on the positions."""
    j, g = master["jacobi"], master["gauss-seidel"]
    cmp = compare("gauss-seidel vs jacobi", g, j, ["q[1]", "q[4]", "q[5]", "q[6]", "dq[4]", "dq[5]"],
                  DEFAULT_STEP)
    print(cmp)
    assert all(w[0] > 1e3 for w in cmp.worst), str(cmp)
    sc = scales(j)
    for name, bound in (("q[4]", 2e-3), ("q[5]", 2e-3), ("dq[4]", 2e-2)):
        assert np.max(np.abs(g[name] - j[name])) < bound * sc[name], name


def test_missing_host_fails_with_what_to_install():
    with pytest.raises(pytest.fail.Exception, match="pip install no-such-host"):
        require_module("railcart_no_such_host_module", "pip install no-such-host")
