"""railcart check-fmu (railcart.fmi.check): what an FMU needs where it runs, checked for real.

The interpreter without numpy is a fresh venv (no packages at all); the native-host verdict is
compared with what a native host (tests/native/host.c, no Python in it) actually does with the
same runtime file and PATH.
"""

import os
import shutil
import subprocess
import sys
import sysconfig
import zipfile
from pathlib import Path

import pytest
from fmpy import read_model_description

from railcart import cli
from railcart.fmi import check, ctable, docs
from railcart.runtime import register_python

HERE = Path(__file__).resolve().parent
MINOR = sysconfig.get_python_version()


@pytest.fixture(scope="module")
def bare_python(tmp_path_factory) -> str:
    """A CPython of this version with nothing installed (no numpy, no scipy, no fmpy)."""
    env = tmp_path_factory.mktemp("bare") / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(env)], check=True, capture_output=True)
    python = env / "bin" / "python"
    res = subprocess.run([str(python), "-c", "import numpy"], capture_output=True, text=True)
    assert res.returncode != 0, "the bare venv sees a numpy"
    return str(python)


def texts(report, section, status):
    return [f.text for f in report.findings if f.section == section and f.status == status]


@pytest.mark.slow  # probes in other processes
def test_this_interpreter_is_ready_for_both_fmus(fmu_dir):
    for model in ("RailCart", "MotorCharacteristic"):
        r = check.check(fmu_dir / f"{model}.fmu", hosts=("python",))
        assert r.ok and r.ready("Python host"), r.text()
        assert r.model == model and r.target["python"] == MINOR
        ok = " | ".join(texts(r, "Python host", check.OK))
        assert "fmpy validate: no problems" in texts(r, "FMU", check.OK)
        assert f"CPython {MINOR}, one the FMU was tested with" in ok and "numpy" in ok
        assert "compiled library" in ok and "layout checked by railcart_" in ok
        assert f"binaries/linux64/{model}_pythonfmu.so loads" in ok and "a two-step run with fmpy" in ok


@pytest.mark.slow  # creates a venv
def test_a_python_without_numpy_is_named(fmu_dir, bare_python):
    r = check.check(fmu_dir / "RailCart.fmu", python=bare_python, hosts=("python",))
    assert not r.ok and not r.ready("Python host")
    missing = texts(r, "Python host", check.MISSING)
    assert any(t.startswith("numpy missing") and "No module named 'numpy'" in t for t in missing), r.text()
    # scipy is optional for RailCart (only for solvers 1..4 / without the compiled stepper): a warning
    assert any(t.startswith("scipy missing") for t in texts(r, "Python host", check.WARNING)), r.text()
    fix = next(f.fix for f in r.findings if f.text.startswith("numpy missing"))
    assert f"{bare_python} -m pip install 'numpy>=1.24'" in fix
    assert "no trial run" not in r.text() and "two-step run" not in r.text()  # not tried without numpy


@pytest.mark.slow  # probes in other processes
def test_command_exit_status_and_message(fmu_dir, bare_python, capsys):
    fmu = str(fmu_dir / "MotorCharacteristic.fmu")
    assert cli.main(["check-fmu", fmu, "--python", bare_python, "--host", "python"]) == 1
    out = capsys.readouterr().out
    assert "MISSING   numpy missing in this interpreter" in out and "Python host NOT ready" in out
    assert "scipy" not in out  # MotorCharacteristic needs numpy only
    assert cli.main(["check-fmu", fmu, "--host", "python"]) == 0
    assert "MotorCharacteristic.fmu: Python host ready" in capsys.readouterr().out


@pytest.mark.slow  # probes the FMU in other processes
def test_the_documentation_says_where_the_fmu_runs(fmu_dir):
    for model in ("RailCart", "MotorCharacteristic"):
        with zipfile.ZipFile(fmu_dir / f"{model}.fmu") as z:
            entries = {n: z.read(n) for n in z.namelist() if not n.endswith("/")}
        page = entries["documentation/index.html"].decode()
        t = check.target_of(entries, model)
        assert t["platform"] == "linux64" and t["python"] == MINOR
        assert t["libpython"] == register_python.libpython()[1]
        assert t["requirements"] == entries["resources/requirements.txt"].decode().strip()
        assert set(docs.TARGET_KEYS) <= set(t)
        for part in (f"CPython {MINOR}", "linux64 only", f"python{MINOR} -m venv",
                     f"python -m pythonfmu deploy -f {model}.fmu", "resources/register_python.py",
                     f"railcart check-fmu {model}.fmu", f"python-{MINOR}.conf"):
            assert part in page, part
        # an FMU without these tags: the wrapper's compiled-in version and soname are read instead
        del entries["documentation/index.html"]
        old = check.target_of(entries, model)
        assert (old["python"], old["libpython"]) == (t["python"], t["libpython"])


@pytest.mark.slow  # probes in other processes
def test_a_broken_compiled_library_is_reported(fmu_dir, tmp_path, bare_python):
    """The cart's compiled stepper replaced by garbage: a warning (the FMU falls back), and scipy,
    its fallback, becomes a requirement where it is missing."""
    src = fmu_dir / "RailCart.fmu"
    broken = tmp_path / "RailCart.fmu"
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(broken, "w") as zout:
        for info in zin.infolist():
            data = zin.read(info.filename)
            if info.filename.endswith(".so") and "/physics/" in info.filename:
                data = b"not a library"
            zout.writestr(info, data)
    r = check.check(broken, hosts=("python",))
    warn = " | ".join(texts(r, "Python host", check.WARNING))
    assert "compiled library" in warn and "does not load" in warn, r.text()
    assert r.ready("Python host"), r.text()  # scipy is there: slower, not missing
    r = check.check(broken, python=bare_python, hosts=("python",))
    missing = texts(r, "Python host", check.MISSING)
    assert any(t.startswith("scipy is needed: a compiled library") for t in missing), r.text()


def test_requirement_lines_and_versions():
    reqs = check.requirements("numpy>=1.24\nscipy>=1.10  # only for solver = 1..4\n\n# comment\n")
    assert [(q.name, q.spec, q.required) for q in reqs] == [("numpy", ">=1.24", True),
                                                            ("scipy", ">=1.10", False)]
    assert check.requirements("")[0].name == "numpy"  # the loader needs it always
    assert check.meets("2.4.6", ">=1.24") and check.meets("1.24", ">=1.24")
    assert not check.meets("1.23.5", ">=1.24")
    assert check.meets("1.5", ">=1.0,<2") and not check.meets("2.0", ">=1.0,<2")


def test_not_an_fmu(tmp_path):
    bad = tmp_path / "x.fmu"
    bad.write_text("no zip")
    r = check.check(bad)
    assert not r.ok and "cannot be read as an FMU" in r.missing()[0].text


# ---- the native-host verdict against a native host -----------------------------------------------
@pytest.fixture(scope="module")
def native_host(tmp_path_factory) -> Path:
    if shutil.which("gcc") is None:
        pytest.fail("gcc is needed to compile the native test host: apt-get install -y gcc")
    exe = tmp_path_factory.mktemp("host") / "host"
    subprocess.run(["gcc", "-O2", "-o", str(exe), str(HERE / "native" / "host.c"),
                    f"-I{ctable.fmi_headers()}", "-ldl"], check=True, capture_output=True)
    return exe


def _runs_in_native_host(host: Path, fmu: Path, where: Path, env: dict) -> tuple[bool, str]:
    md = read_model_description(str(fmu))
    d = where / "extracted"
    shutil.rmtree(d, ignore_errors=True)
    with zipfile.ZipFile(fmu) as z:
        z.extractall(d)
    res = subprocess.run([str(host), str(d), md.coSimulation.modelIdentifier, md.guid, "2", "0.001"],
                         capture_output=True, text=True, timeout=600, env=env, cwd=where)
    return "DONE" in res.stdout and "INSTANTIATE_FAILED" not in res.stdout, res.stdout + res.stderr


def _stdlib_only_home(folder: Path) -> Path:
    """An installation prefix with this Python's standard library and no site-packages."""
    stdlib = Path(os.__file__).parent
    lib = folder / "lib" / stdlib.name
    lib.mkdir(parents=True)
    for entry in stdlib.iterdir():
        if entry.name != "site-packages":
            (lib / entry.name).symlink_to(entry)
    return folder


@pytest.mark.slow  # probes in other processes
@pytest.mark.parametrize("setup", ["registered", "home without numpy", "nothing registered"])
def test_native_verdict_agrees_with_a_native_host(setup, native_host, fmu_dir, tmp_path, monkeypatch):
    config = tmp_path / "config"
    rt = config / "railcart" / f"python-{MINOR}.conf"
    if setup == "registered":  # this environment (with numpy), as railcart build registers it
        monkeypatch.setenv("XDG_CONFIG_HOME", str(config))
        register_python.register(str(rt))
    elif setup == "home without numpy":
        home = _stdlib_only_home(tmp_path / "home")
        rt.parent.mkdir(parents=True, mode=0o700)
        rt.write_text(f"railcart-runtime 1\npython={sys.executable}\n"
                      f"libpython={register_python.libpython()[0]}\nhome={home}\n")
        rt.chmod(0o600)
    env = {"PATH": "/usr/bin:/bin", "LANG": "C.UTF-8", "XDG_CONFIG_HOME": str(config)}
    for name in ("PYTHONHOME", "PYTHONPATH", "LD_LIBRARY_PATH"):
        monkeypatch.delenv(name, raising=False)
    monkeypatch.setenv("PATH", env["PATH"])
    monkeypatch.setenv("XDG_CONFIG_HOME", env["XDG_CONFIG_HOME"])
    fmu = fmu_dir / "MotorCharacteristic.fmu"
    r = check.check(fmu, hosts=("native",))
    ran, log = _runs_in_native_host(native_host, fmu, tmp_path, env)
    assert r.ready("native host") == ran, f"check-fmu:\n{r.text()}\n\nnative host:\n{log}"
    if setup == "registered":
        assert ran and f"runtime file {rt} (trusted)" in texts(r, "native host", check.OK)
    if setup == "home without numpy":
        assert not ran and "numpy" in log
        missing = texts(r, "native host", check.MISSING)
        assert any(t.startswith("numpy missing for native hosts") for t in missing), r.text()
