"""A normal install: a wheel of the checkout in a fresh venv runs from another directory.

Slow (a fresh venv gets every dependency, about 1 min with pip's cache): ``-m "not slow"``
leaves it out, CI runs it. The venv sees nothing of the checkout (no PYTHONPATH); its
``railcart demo`` writes no runtime file, ``railcart register-python`` writes one of the test's own.
"""

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
NOT_SOURCES = (".git", "build", "out", "dist", "__pycache__", "*.egg-info", ".pytest_cache", ".ruff_cache",
               ".venv", "*.fmu", "*.ssp", "*.so")


def _run(cmd, cwd, env, timeout=1200):
    res = subprocess.run([str(c) for c in cmd], cwd=cwd, env=env, capture_output=True, text=True,
                         timeout=timeout)
    assert res.returncode == 0, f"{' '.join(map(str, cmd))} failed ({res.returncode}):\n" \
                                f"{res.stdout[-4000:]}\n{res.stderr[-4000:]}"
    return res.stdout


def _files(folder: Path) -> set[str]:
    return {p.relative_to(folder).as_posix() for p in folder.rglob("*")
            if p.is_file() and "__pycache__" not in p.parts}


@pytest.mark.slow
@pytest.mark.first
def test_wheel_in_a_fresh_venv_builds_runs_and_finds_the_scenarios(tmp_path):
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME", "VIRTUAL_ENV")}
    env.update(XDG_CONFIG_HOME=str(tmp_path / "config"), RAILCART_CACHE_DIR=str(tmp_path / "cache"),
               MPLBACKEND="Agg", PIP_DISABLE_PIP_VERSION_CHECK="1")
    # the wheel, from a copy (setuptools writes build/ and *.egg-info into the tree it builds)
    src = tmp_path / "src"
    shutil.copytree(ROOT, src, ignore=shutil.ignore_patterns(*NOT_SOURCES))
    _run([sys.executable, "-m", "pip", "wheel", "--no-deps", "-w", tmp_path / "wheels", src], tmp_path, env)
    wheel = next((tmp_path / "wheels").glob("railcart-*.whl"))
    venv = tmp_path / "venv"
    _run([sys.executable, "-m", "venv", venv], tmp_path, env)
    # --no-compile: pip's byte-compiling of every dependency is half the install's time; the
    # modules a run imports are compiled when first imported, as after any install
    _run([venv / "bin" / "python", "-m", "pip", "install", "--no-compile", wheel], tmp_path, env)
    bin_ = venv / "bin"
    env["PATH"] = f"{bin_}{os.pathsep}{env.get('PATH', '')}"

    run = tmp_path / "elsewhere"
    run.mkdir()
    out = _run([bin_ / "railcart", "--version"], run, env)
    assert out.startswith("railcart 0.1") and "installed package" in out and str(venv) in out, out
    where = json.loads(_run([bin_ / "python", "-c", (
        "import json; from railcart import paths; from railcart.cosim.scenarios import scenario; "
        "from railcart.cosim.engine import fmus; "
        "print(json.dumps({'checkout': str(paths.checkout()), 'data': str(paths.data_root()), "
        "'scenarios': str(scenario.scenario_folder()), 'fmu_src': str(paths.fmu_src()), "
        "'examples': str(paths.examples()), 'build': str(fmus.default_dir()), "
        "'full_cycle': str(scenario.find('full_cycle'))}))")], run, env))
    assert where["checkout"] == "None" and "site-packages" in where["data"], where
    assert where["build"] == str(run / "build"), where
    assert Path(where["full_cycle"]) == Path(where["scenarios"]) / "full_cycle.toml"
    # one copy in the repository, the same files in the package
    models = {f for f in _files(ROOT / "fmu_src") if f.endswith((".py", ".md", ".c"))}
    assert _files(Path(where["fmu_src"])) == models
    assert _files(Path(where["examples"])) == _files(ROOT / "examples")

    out = _run([bin_ / "railcart", "demo", "--stop-time", "0.2"], run, env)
    for f in ("build/RailCart.fmu", "build/MotorCharacteristic.fmu", "build/RailCartSystem.ssp",
              "out/paper_start_lifting.csv", "out/full_cycle.csv", "out/fig4_coupling_torque.png"):
        assert (run / f).is_file(), f"{f} missing after railcart demo:\n{out}"
    # no runtime file (matplotlib may keep its own folder in the configuration)
    assert not (tmp_path / "config" / "railcart").exists(), list((tmp_path / "config").rglob("*"))
    out = _run([bin_ / "railcart", "register-python"], run, env)
    rt = tmp_path / "config" / "railcart" / f"python-{sys.version_info[0]}.{sys.version_info[1]}.conf"
    assert f"registered {bin_ / 'python'}" in out and rt.is_file(), out
    _run([bin_ / "railcart", "simulate", "start_lowering", "--stop-time", "0.05"], run, env)
    assert (run / "out" / "start_lowering.csv").is_file()
    out = _run([bin_ / "railcart", "check-fmu", run / "build" / "RailCart.fmu", "--host", "python"], run, env)
    assert "RailCart.fmu: Python host ready" in out, out
