"""The FMUs under every CPython minor this machine has, and what their documentation and check-fmu
say of it (one rule: ``railcart.runtime.loader.PYTHON_MIN``, ``PYTHON_TESTED``).

- every minor of PYTHON_TESTED that this machine has (pyenv's newest patch release of it, this
  interpreter for its own minor) and Debian's python3.11 (always: missing fails), each in a venv
  with fmpy, numpy and scipy kept in pytest's cache: as a Python host (``tests/native/pyver_run.py``
  on the native hot path and with ``RAILCART_HOT_PATH=0``) the outputs of this interpreter bit for
  bit, without a warning; registered by the FMU's own ``register_python.py`` as the Python of a
  native host (``tests/native/host.c``), the same outputs; ``check-fmu`` says ready for both hosts
  and names the registered interpreter;
- every older minor pyenv has: refused with a message (fmi2Instantiate NULL, never a crash), not
  registered, and check-fmu says NOT ready;
- a minor newer than the tested ones (where pyenv has one): runs, with the warning check-fmu gives.

A minor pyenv does not have on a machine (CI's may have none) is skipped with the reason.
"""

import ast
import json
import os
import re
import shutil
import subprocess
import sys
import sysconfig
import zipfile
from pathlib import Path

import pytest
from conftest import DEBIAN_PYTHON, cached_venv
from fmpy import read_model_description

from railcart import cli
from railcart.fmi import builder, check, shim
from railcart.runtime import loader

HERE = Path(__file__).resolve().parent
RUN = HERE / "native" / "pyver_run.py"
MINOR = sysconfig.get_python_version()  # the build's: the FMUs of this session are built with it
PYENV_VERSIONS = Path(os.environ.get("PYENV_ROOT") or Path.home() / ".pyenv") / "versions"
TIMEOUT = 600


def pyenv_pythons() -> dict[str, Path]:
    """minor ('3.12') -> python3 of pyenv's newest CPython release of that minor on this machine."""
    found = {}
    for d in PYENV_VERSIONS.glob("*") if PYENV_VERSIONS.is_dir() else []:
        m = re.fullmatch(r"(\d+)\.(\d+)\.(\d+)", d.name)
        if m and (d / "bin" / "python3").is_file():
            found[tuple(int(x) for x in m.groups())] = d / "bin" / "python3"
    return {f"{v[0]}.{v[1]}": exe for v, exe in sorted(found.items())}  # the newest patch last: kept


PYENV = pyenv_pythons()
TESTED = [loader.minor_text(v) for v in loader.PYTHON_TESTED]
OLDER = [m for m in PYENV if loader.python_problem(tuple(int(x) for x in m.split(".")))]
NEWER = [m for m in PYENV if loader.untested_python(tuple(int(x) for x in m.split(".")))]
HOSTED = ["debian-3.11", *TESTED]  # the Pythons that must run the FMUs as the build's does


def _or_none(minors: list[str], what: str) -> list:
    return minors or [pytest.param(None, marks=pytest.mark.skip(reason=f"pyenv has no CPython {what} on this "
                                                                        f"machine ({PYENV_VERSIONS})"))]


def venv_python(request, label: str) -> Path:
    """The interpreter of label with fmpy, numpy, scipy: a venv of it in pytest's cache."""
    if label == "debian-3.11":
        return request.getfixturevalue("debian_python")
    if label == MINOR:
        return Path(sys.executable)  # the test environment itself
    if label not in PYENV:
        pytest.skip(f"no CPython {label} on this machine (pyenv: {PYENV_VERSIONS})")
    return cached_venv(request.config, PYENV[label], f"railcart-python{label}-venv")


def minor_of(label: str) -> str:
    return label.rsplit("-", 1)[-1]


#: the BLAS/OpenMP thread counts, fixed for every run compared here: Radau's linear algebra
#: (OpenBLAS) rounds differently with another thread count, and a Dask nanny of an earlier test in
#: the same pytest worker leaves OMP_NUM_THREADS=1 ... in os.environ (the full suite only)
THREADS = {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}


def host_env(**extra) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME", "RAILCART_HOT_PATH")}
    return {**env, **THREADS, **extra}


def run_python_host(python: Path, fmu_dir: Path, out: Path, hot: str) -> dict:
    res = subprocess.run([str(python), str(RUN), str(fmu_dir), str(out)], capture_output=True, text=True,
                         timeout=TIMEOUT, env=host_env(RAILCART_HOT_PATH=hot))
    assert res.returncode == 0 and out.is_file(), f"{python} {RUN} failed ({res.returncode}):\n" \
                                                  f"{res.stdout[-3000:]}\n{res.stderr[-3000:]}"
    return json.loads(out.read_text())


@pytest.fixture(scope="module")
def reference(fmu_dir, tmp_path_factory) -> dict[str, dict]:
    """pyver_run.py under this interpreter (the build's), on the hot path ("1") and in Python ("0")."""
    out = tmp_path_factory.mktemp("reference")
    return {hot: run_python_host(Path(sys.executable), fmu_dir, out / f"{hot}.json", hot) for hot in "10"}


@pytest.fixture(scope="module")
def native_host(tmp_path_factory) -> Path:
    if shutil.which("gcc") is None:
        pytest.fail("gcc is needed to compile the native test host: apt-get install -y gcc")
    exe = tmp_path_factory.mktemp("host") / "host"
    subprocess.run(["gcc", "-O2", "-o", str(exe), str(HERE / "native" / "host.c"), f"-I{shim.fmi_headers()}",
                    "-ldl"], check=True, capture_output=True)
    return exe


def extracted(fmu: Path, where: Path) -> Path:
    d = where / fmu.stem
    shutil.rmtree(d, ignore_errors=True)
    with zipfile.ZipFile(fmu) as z:
        z.extractall(d)
    return d


def run_native(host: Path, folder: Path, case: str, config: Path, hot: str = "1") -> tuple[dict, str]:
    """A case of pyver_run.py (the same inputs and steps) in the C host, no Python in it but the one
    the runtime file in config names; (outputs as hex floats, the host's output)."""
    model, reals, ints, steps, h = _cases()[case]
    md = read_model_description(str(folder / "modelDescription.xml"))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    outputs = [v.name for v in md.modelVariables if v.causality == "output" and v.type == "Real"]
    args = [f"I{vr[k]}={x}" for k, x in ints.items()] + [f"R{vr[k]}={x!r}" for k, x in reals.items()]
    env = {"PATH": "/usr/bin:/bin", "LANG": "C.UTF-8", "XDG_CONFIG_HOME": str(config),
           "RAILCART_HOT_PATH": hot, **THREADS}
    res = subprocess.run([str(host), str(folder), model, md.guid, str(steps), repr(h), *args,
                          *[str(vr[n]) for n in outputs]], capture_output=True, text=True, timeout=TIMEOUT,
                         env=env, cwd=folder.parent)
    text = res.stdout + res.stderr
    assert res.returncode == 0, f"the native host crashed ({res.returncode}):\n{text}"
    by_vr = {int(p[1]): float(p[2]).hex() for p in (line.split() for line in res.stdout.splitlines())
             if p[0] == "VALUE" and p[3] == "0"}
    return {n: by_vr[vr[n]] for n in outputs if vr[n] in by_vr}, text


def _cases() -> dict:
    """pyver_run.CASES (read from the file: it imports fmpy at the top, for the Python it runs in)."""
    tree = ast.parse(RUN.read_text())
    node = next(n for n in tree.body if isinstance(n, ast.Assign) and n.targets[0].id == "CASES")
    return ast.literal_eval(node.value)


def texts(report, section, status):
    return [f.text for f in report.findings if f.section == section and f.status == status]


def has_scipy(python: Path) -> bool:
    return subprocess.run([str(python), "-c", "import scipy"], capture_output=True).returncode == 0


# ---- the Pythons the FMUs are tested with ---------------------------------------------------------
@pytest.mark.slow  # a venv per minor (cached), the FMUs in other processes
@pytest.mark.parametrize("label", HOSTED)
def test_python_host_gives_the_builds_results_bit_for_bit(label, request, fmu_dir, reference, tmp_path):
    python = venv_python(request, label)
    scipy = has_scipy(python)
    for hot in "10":
        got = run_python_host(python, fmu_dir, tmp_path / f"{hot}.json", hot)
        assert got["version"].startswith(minor_of(label) + "."), got["version"]
        assert got["messages"] == [], got["messages"]  # no warning: a tested minor
        ref = reference[hot]["cases"]
        assert set(got["cases"]) == set(ref) - (set() if scipy else {"cart_radau"})
        for case, out in got["cases"].items():
            assert out == ref[case], f"{label}, hot path {hot}, {case}: differs from CPython {MINOR}"
        assert got["cases"]["cart"]["state_restored_equal"]


@pytest.mark.slow  # a venv per minor (cached), a native host in other processes, check-fmu's probes
@pytest.mark.parametrize("label", HOSTED)
def test_native_host_runs_on_that_python_and_check_fmu_says_so(label, request, fmu_dir, reference,
                                                                native_host, tmp_path, monkeypatch):
    python = venv_python(request, label)
    minor = minor_of(label)
    config = tmp_path / "config"
    cart = extracted(fmu_dir / "RailCart.fmu", tmp_path)
    # the FMU's own script registers that Python, in the file this FMU's wrapper reads (the build's minor)
    res = subprocess.run([str(python), str(cart / "resources" / "register_python.py")], capture_output=True,
                         text=True, timeout=120, env=host_env(XDG_CONFIG_HOME=str(config)))
    rt = config / "railcart" / f"python-{MINOR}.conf"
    assert res.returncode == 0 and rt.is_file(), res.stdout + res.stderr
    assert f"registered {python} (CPython {minor}." in res.stdout and str(rt) in res.stdout, res.stdout
    assert f"version={minor}\n" in rt.read_text()
    motor = extracted(fmu_dir / "MotorCharacteristic.fmu", tmp_path)
    cases = [(cart, "cart", "1"), (cart, "cart", "0"), (motor, "motor", "1"), (motor, "motor", "0")]
    cases += [(cart, "cart_radau", "0")] if has_scipy(python) else []
    for folder, case, hot in cases:
        got, text = run_native(native_host, folder, case, config, hot)
        assert "DONE" in text and "LOG" not in text, text  # no message at all
        assert got == reference[hot]["cases"][case]["values"], f"{label} in a native host, {case}, hot {hot}"
    # check-fmu, in the environment of that native host
    for name in ("PYTHONHOME", "PYTHONPATH", "LD_LIBRARY_PATH"):
        monkeypatch.delenv(name, raising=False)
    monkeypatch.setenv("PATH", "/usr/bin:/bin")
    monkeypatch.setenv("XDG_CONFIG_HOME", str(config))
    r = check.check(fmu_dir / "RailCart.fmu", python=str(python))
    assert r.ok and r.ready("Python host") and r.ready("native host"), r.text()
    tested = f"CPython {minor}, one the FMU was tested with"
    assert any(tested in t for t in texts(r, "Python host", check.OK)), r.text()
    native = texts(r, "native host", check.OK)
    assert f"it names the interpreter {python} (CPython {minor}): exists, trusted" in native, r.text()
    assert any(t.startswith("numpy") and "importable for native hosts" in t for t in native), r.text()


# ---- older Pythons: refused, and said so ----------------------------------------------------------
def _handmade_runtime_file(python: Path, config: Path) -> Path:
    """What register_python.py would write for python (which refuses to): its libpython and home."""
    q = ("import sys, sysconfig; print(sysconfig.get_config_var('LIBDIR')); "
         "print(sysconfig.get_config_var('INSTSONAME')); print(sys.base_prefix); "
         "print(sys.version.split()[0])")
    libdir, soname, home, version = subprocess.run([str(python), "-c", q], capture_output=True, text=True,
                                                   check=True).stdout.split()
    rt = config / "railcart" / f"python-{MINOR}.conf"
    rt.parent.mkdir(parents=True, mode=0o700)
    rt.write_text(f"railcart-runtime 1\npython={python}\nversion={'.'.join(version.split('.')[:2])}\n"
                  f"libpython={libdir}/{soname}\nhome={home}\n")
    rt.chmod(0o600)
    return rt


@pytest.mark.slow  # native hosts and probes in other processes
@pytest.mark.parametrize("minor", _or_none(OLDER, f"older than {TESTED[0]}"))
def test_an_older_python_is_refused_and_check_fmu_says_so(minor, fmu_dir, native_host, tmp_path,
                                                           monkeypatch):
    python = PYENV[minor]
    motor = extracted(fmu_dir / "MotorCharacteristic.fmu", tmp_path)
    res = subprocess.run([str(python), str(motor / "resources" / "register_python.py")], capture_output=True,
                         text=True, timeout=120, env=host_env(XDG_CONFIG_HOME=str(tmp_path / "refused")))
    assert res.returncode != 0 and not (tmp_path / "refused" / "railcart").exists(), res.stdout
    config = tmp_path / "config"
    _handmade_runtime_file(python, config)
    _, text = run_native(native_host, motor, "motor", config)
    assert "INSTANTIATE_FAILED" in text, text
    if minor == "3.6":  # loader.py does not even parse there (from __future__ import annotations)
        assert "SyntaxError" in text, text
    else:
        assert f"Python {minor} is too old: the FMU needs CPython {loader.minor_text(loader.PYTHON_MIN)}" \
               in text, text
        assert f"Python {minor} is too old" in res.stderr, res.stdout + res.stderr
    monkeypatch.setenv("PATH", "/usr/bin:/bin")
    monkeypatch.setenv("XDG_CONFIG_HOME", str(config))
    r = check.check(fmu_dir / "MotorCharacteristic.fmu", python=str(python))
    assert r.verdict("Python host") == "NOT ready" and r.verdict("native host") == "NOT ready", r.text()
    assert any("too old" in t for t in texts(r, "Python host", check.MISSING)), r.text()
    assert any(t.startswith("the registered Python: too old") for t in texts(r, "native host", check.MISSING))


@pytest.mark.slow  # a venv per minor (cached), the FMUs in other processes
@pytest.mark.parametrize("minor", _or_none(NEWER, f"newer than {TESTED[-1]}"))
def test_a_newer_python_than_tested_runs_with_a_warning(minor, request, fmu_dir, tmp_path):
    python = cached_venv(request.config, PYENV[minor], f"railcart-python{minor}-venv")
    got = run_python_host(python, fmu_dir, tmp_path / "out.json", "1")
    assert got["messages"] and all(f"Python {minor} is newer than the minors" in m for m in got["messages"])
    r = check.check(fmu_dir / "MotorCharacteristic.fmu", python=str(python), hosts=("python",))
    assert any("newer than the minors" in t for t in texts(r, "Python host", check.WARNING)), r.text()


# ---- the rule, where it is written ----------------------------------------------------------------
def test_the_fmus_code_parses_as_the_oldest_python_it_claims():
    """Syntax newer than PYTHON_MIN in anything an FMU carries would break that minor (also where
    this machine has no such Python)."""
    for spec in builder.models():
        for rel in builder.runtime_files(spec):
            if rel.endswith(".py"):
                ast.parse((builder.PACKAGE_DIR / rel).read_text(), rel, feature_version=loader.PYTHON_MIN)
        ast.parse(spec.script.read_text(), str(spec.script), feature_version=loader.PYTHON_MIN)


def test_the_rule_of_versions():
    assert loader.python_problem((3, 9)) and loader.python_problem((2, 7))
    assert all(loader.python_problem(v) is None and loader.untested_python(v) is None
               for v in loader.PYTHON_TESTED)
    newer = (loader.PYTHON_TESTED[-1][0], loader.PYTHON_TESTED[-1][1] + 1)
    assert loader.python_problem(newer) is None and "newer than the minors" in loader.untested_python(newer)
    t = {"python": "3.11", "python-min": "3.10", "python-tested": "3.10 3.11 3.12 3.13"}
    assert check.python_fits(t, "CPython", "3.12")[0] == check.OK
    assert check.python_fits(t, "CPython", "3.9")[0] == check.MISSING
    assert check.python_fits(t, "CPython", "3.14")[0] == check.WARNING
    assert check.python_fits(t, "PyPy", "3.11")[0] == check.MISSING
    old = {"python": "3.11"}  # an FMU built before the tags: its build minor only
    assert check.python_fits(old, "CPython", "3.11")[0] == check.OK
    assert check.python_fits(old, "CPython", "3.12")[0] == check.MISSING


def test_the_fmu_knows_its_build_minor_and_documents_the_rule(fmu_dir, tmp_path):
    """The bundled loader names the runtime file its wrapper reads; the page and its tags say the rule."""
    import importlib.util

    folder = extracted(fmu_dir / "MotorCharacteristic.fmu", tmp_path)
    path = next((folder / "resources").glob("railcart_*/runtime/loader.py"))
    spec = importlib.util.spec_from_file_location("bundled_loader", path)
    bundled = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bundled)
    assert bundled.fmu_python() == sys.version_info[:2] and loader.fmu_python() is None
    assert bundled.runtime_file().endswith(f"/railcart/python-{MINOR}.conf")
    wrapper = (folder / "binaries" / "linux64" / "MotorCharacteristic.so").read_bytes()
    assert f"python-{MINOR}.conf".encode() in wrapper and loader.supported_text().encode() in wrapper
    page = (folder / "documentation" / "index.html").read_text()
    t = check.target_of({"documentation/index.html": page.encode()}, "MotorCharacteristic")
    assert t["python-min"] == "3.10" and t["python-tested"].split() == TESTED
    assert f"CPython {t['python-min']} or newer" in page and ", ".join(TESTED) in page


# ---- registration only on request -----------------------------------------------------------------
def test_register_python_command_writes_the_runtime_file(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("XDG_CONFIG_HOME", str(tmp_path))
    rt = tmp_path / "railcart" / f"python-{MINOR}.conf"
    assert cli.main(["register-python"]) == 0
    assert f"registered {sys.executable}" in capsys.readouterr().out and rt.is_file()
    assert f"python={sys.executable}\n" in rt.read_text() and oct(rt.stat().st_mode & 0o777) == "0o600"
    rt.unlink()
    # another interpreter: its own process writes the file of the FMUs this railcart builds
    assert cli.main(["register-python", "--python", str(DEBIAN_PYTHON)]) == 0
    assert f"registered {DEBIAN_PYTHON} (CPython 3.11." in capsys.readouterr().out
    assert f"python={DEBIAN_PYTHON}\n" in rt.read_text()
    assert cli.main(["register-python", "--python", str(tmp_path / "no-python")]) == 1


def test_register_python_for_fmus_built_with_another_minor(fmu_dir, tmp_path, monkeypatch, capsys):
    """--fmu: the runtime file that FMU's wrapper reads (named after the Python it was built with)."""
    monkeypatch.setenv("XDG_CONFIG_HOME", str(tmp_path / "config"))
    other = tmp_path / "Other.fmu"  # as if built with CPython 3.12: its documentation says so
    with zipfile.ZipFile(fmu_dir / "MotorCharacteristic.fmu") as zin, zipfile.ZipFile(other, "w") as zout:
        for info in zin.infolist():
            data = zin.read(info.filename)
            if info.filename == "documentation/index.html":
                data = data.replace(f"name='railcart:python' content='{MINOR}'".encode(),
                                    b"name='railcart:python' content='3.12'")
            zout.writestr(info, data)
    assert cli.main(["register-python", "--fmu", str(other)]) == 0
    assert (tmp_path / "config" / "railcart" / "python-3.12.conf").is_file(), capsys.readouterr().out
    assert cli.main(["register-python", "--fmu", str(fmu_dir / "MotorCharacteristic.fmu")]) == 0
    assert (tmp_path / "config" / "railcart" / f"python-{MINOR}.conf").is_file()
    (tmp_path / "x.fmu").write_text("no zip")
    assert cli.main(["register-python", "--fmu", str(tmp_path / "x.fmu")]) == 1


def test_build_registers_only_when_asked(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("XDG_CONFIG_HOME", str(tmp_path / "config"))
    monkeypatch.setattr(builder, "build_all", lambda dest=None, log=print: [])
    assert cli.main(["build", "--dest", str(tmp_path / "b")]) == 0
    assert not (tmp_path / "config").exists()
    assert cli.main(["build", "--dest", str(tmp_path / "b"), "--register"]) == 0
    assert (tmp_path / "config" / "railcart" / f"python-{MINOR}.conf").is_file()
    assert "registered" in capsys.readouterr().out
