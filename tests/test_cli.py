"""The command line under bad input (refused with file, key, value or the limit, before any FMU
is loaded, never a traceback; output files stay in the output folder) and its start cost
(what `import railcart.cli` and a simulate run import, the cached stability limit)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from railcart.cli import main
from railcart.cosim.engine import stability
from railcart.cosim.engine.master import check_step
from railcart.cosim.results.report import find_peaks
from railcart.cosim.scenarios.scenario import MAX_ROWS, MIN_STEP, ScenarioError, check_grid, load, output_file

ROOT = Path(__file__).resolve().parents[1]
SRC = ROOT / "src"

BASE = """
[simulation]
stop_time = 0.01
[motors.travel]
preset = "travel_kloss"
[[schedule]]
name = "start"
at = 0.0
travel = "forward"
"""


@pytest.fixture(autouse=True)
def _in_tmp(tmp_path, monkeypatch):
    """Every test runs in its own folder: a default out/ would be written there."""
    monkeypatch.chdir(tmp_path)


def _simulate(tmp_path, text: str | bytes, *args: str, capsys) -> tuple[int, str]:
    """railcart simulate on a scenario file written from text, in tmp_path/work; (exit code, stderr).
    --fmu-dir names a folder that does not exist: a run that got as far as the FMUs would build
    them there."""
    work = tmp_path / "work"
    work.mkdir(exist_ok=True)
    path = work / "scenario.toml"
    path.write_bytes(text if isinstance(text, bytes) else text.encode())
    code = main(["simulate", str(path), "--fmu-dir", str(tmp_path / "fmus"), *args])
    assert not (tmp_path / "fmus").exists(), "the run got as far as building the FMUs"
    return code, capsys.readouterr().err


# ---- output paths derived from the name stay in the output folder ---------------------------
@pytest.mark.parametrize("name,problem", [
    ("../../escaped", "path separator '/'"),
    ("/tmp/escaped_abs", "path separator '/'"),
    ("..", "starts with '.'"),
    ("a\\\\b", "path separator '\\\\'"),
    ("C:escaped", "path separator ':'"),
    ("bad\\u0007bell", "control character U+0007"),
    ("new\\nline", "control character U+000A"),
    ("spoof\\u202Egpj.exe", "control character U+202E"),
    ("x" * 101, "more than MAX_NAME = 100"),
])
def test_a_name_that_is_no_plain_file_name_is_refused(tmp_path, capsys, name, problem):
    code, err = _simulate(tmp_path, f'name = "{name}"\n' + BASE, capsys=capsys)
    assert code == 1
    assert err.startswith(f"railcart simulate: error: {tmp_path / 'work' / 'scenario.toml'}: name = ")
    assert problem in err and "Traceback" not in err
    written = [*Path("/tmp").glob("escaped*"), *tmp_path.parents[1].glob("escaped*"),
               *tmp_path.rglob("*.csv")]
    assert written == []


def test_the_file_name_as_default_name_is_checked_too(tmp_path):
    path = tmp_path / "bad\x01name.toml"
    path.write_text(BASE)
    with pytest.raises(ScenarioError) as info:
        load(path)
    assert "name (the file name, as the file gives none) = 'bad\\x01name'" in str(info.value)


def test_output_file_stays_in_the_folder(tmp_path):
    assert output_file(tmp_path, "run 1", ".png", prefix="cosim_error_") == tmp_path / "cosim_error_run 1.png"
    for name in ("../x", "/abs", "..", "", "a\x00b"):
        with pytest.raises(ScenarioError, match="scenario name"):
            output_file(tmp_path, name, ".csv")


def test_a_scenario_replaced_with_a_bad_name_is_refused():
    sc = load("paper_start_lifting")
    with pytest.raises(ScenarioError, match="name = '../x'"):
        sc.replace(name="../x")


# ---- values the FMU would refuse: refused when the file is read, before any FMU ---------------
# (change, key = value in the message). Those marked h2 need railcart.physics.parameters'
# ranges, NUMERICS, solver_problem and start_problems (helper h2's branch).
FMU_REFUSES = [
    ("[cart]\nsolver = 9\n", "cart.solver = 9"),  # h2: solver_problem
    ('[initial]\n"q[6]" = 2\n', 'initial."q[6]" = 2.0'),  # h2: start_problems
    ('[initial]\n"q[1]" = 1e300\n', 'initial."q[1]" = 1e+300'),  # h2: start_problems
    ('[initial]\n"dq[1]" = 1e300\n', 'initial."dq[1]" = 1e+300'),  # h2: start_problems
    ('[initial]\n"q[5]" = 100.0\n', 'initial."q[5]" = 100.0'),  # h2: start_problems (rope length)
    ("[cart]\ndefault_tolerance = 1e300\n", "cart.default_tolerance = 1e+300"),  # h2: NUMERICS
    ("[cart]\nrk4_dt = 1e-12\n", "cart.rk4_dt = 1e-12"),  # h2: NUMERICS
    ("[cart]\nR = 1e300\n", "cart.R = 1e+300"),  # h2: ranges of ALL
    ('[motors.hoist]\npreset = "hoist_kloss"\nlambda_k = 1e300\n',
     "motors.hoist.lambda_k = 1e+300"),  # h2: motor ranges
]


@pytest.mark.parametrize("extra,fragment", FMU_REFUSES, ids=[f for _, f in FMU_REFUSES])
def test_a_value_the_fmu_refuses_is_refused_on_reading(tmp_path, capsys, extra, fragment):
    code, err = _simulate(tmp_path, BASE + extra, "-o", str(tmp_path / "x.csv"), capsys=capsys)
    assert code == 1
    assert f"{tmp_path / 'work' / 'scenario.toml'}: {fragment}: " in err, err
    assert "Traceback" not in err and not (tmp_path / "x.csv").exists()


def test_invalid_utf8_names_the_file(tmp_path, capsys):
    code, err = _simulate(tmp_path, b'name = "caf\xe9"\n' + BASE.encode(), capsys=capsys)
    assert code == 1
    assert f"{tmp_path / 'work' / 'scenario.toml'}: not UTF-8 text" in err and "line 1" in err


@pytest.mark.parametrize("text", ['description = "a \\u001b[2J clear"\n', None])
def test_control_characters_in_printed_text_are_refused(tmp_path, text):
    """The description and the entry names are printed: no terminal escapes."""
    body = text + BASE if text else BASE.replace('name = "start"', 'name = "st\\u001bart"')
    path = tmp_path / "s.toml"
    path.write_text(body)
    with pytest.raises(ScenarioError, match="control character U\\+001B"):
        load(path)


# ---- the grid: smallest step, most rows -----------------------------------------------------
def test_a_step_below_the_minimum_is_refused_with_the_limit(tmp_path, capsys):
    code, err = _simulate(tmp_path, BASE, "--step", "1e-300", capsys=capsys)
    assert code == 1 and f"MIN_STEP = {MIN_STEP:g} s" in err and "1e-300" in err
    code, err = _simulate(tmp_path, BASE.replace("stop_time = 0.01", "stop_time = 0.01\nstep = 1e-300"),
                          capsys=capsys)
    assert code == 1 and "simulation.step = 1e-300" in err and "MIN_STEP" in err


@pytest.mark.parametrize("sim,key", [
    ("stop_time = 1e6", None),  # the master's default step, every step recorded: 1e9 rows
    ("stop_time = 1e6\nstep = 0.001", "simulation.step = 0.001"),
    ("stop_time = 1e9\nstep = 1.0\noutput_interval = 1.0", "simulation.output_interval = 1.0"),
    ("stop_time = 1e9\noutput_interval = 1.0", "simulation.output_interval = 1.0"),
])
def test_a_run_of_too_many_rows_is_refused_with_the_limit(tmp_path, capsys, sim, key):
    code, err = _simulate(tmp_path, BASE.replace("stop_time = 0.01", sim), capsys=capsys)
    assert code == 1 and f"MAX_ROWS = {MAX_ROWS:,}" in err and "1e+09 rows" in err, err
    if key:
        assert key in err


def test_stop_time_on_the_command_line_is_checked_too(tmp_path, capsys):
    code, err = _simulate(tmp_path, BASE, "--stop-time", "1e9", capsys=capsys)
    assert code == 1 and "MAX_STEPS" in err


def test_check_grid():
    check_grid(1e-3, 20.0)
    check_grid(1e-3, 5000.0, 0.01)
    for args, limit in (((1e-300, 1.0), "MIN_STEP"), ((1e-3, 1e7), "MAX_STEPS"), ((1e-3, 2000.0), "MAX_ROWS"),
                        ((1e-3, 1e6, 0.5), "MAX_ROWS"), ((float("nan"), 1.0), "positive"),
                        ((1e-3, float("inf")), "positive")):
        with pytest.raises(ScenarioError, match=limit):
            check_grid(*args)


@pytest.mark.parametrize("argv", [["simulate", "x", "--step", "inf"], ["simulate", "x", "--stop-time", "nan"],
                                  ["error", "--steps", "0,1"], ["error", "--steps", "1,nan"]])
def test_non_finite_and_zero_arguments_are_usage_errors(argv, capsys):
    with pytest.raises(SystemExit) as info:
        main(argv)
    assert info.value.code == 2 and "finite" in capsys.readouterr().err


# ---- fast start -------------------------------------------------------------------------------
def _modules_after(code: str, env: dict | None = None) -> set[str]:
    """sys.modules of a fresh interpreter after running code (with this checkout's src)."""
    env = {**os.environ, "PYTHONPATH": str(SRC), **(env or {})}
    code += "\nimport sys, json; print(json.dumps(sorted(sys.modules)))"
    out = subprocess.run([sys.executable, "-c", code],
                         capture_output=True, text=True, env=env, check=True, cwd=ROOT)
    return set(json.loads(out.stdout.strip().splitlines()[-1]))


def _heavy(mods: set[str], *packages: str) -> list[str]:
    """The modules of these top-level packages among mods."""
    return sorted(m for m in mods if m.split(".")[0] in packages)


def test_help_imports_neither_numpy_nor_the_master():
    mods = _modules_after("import contextlib, io\nfrom railcart.cli import main\n"
                          "with contextlib.redirect_stdout(io.StringIO()):\n"
                          "    try:\n        main(['--help'])\n    except SystemExit:\n        pass")
    assert _heavy(mods, "numpy", "scipy", "matplotlib", "fmpy") == []
    assert "railcart.cosim.engine.master" not in mods


def test_the_simulate_job_imports_neither_matplotlib_nor_scipy_signal():
    mods = _modules_after("import railcart.cosim.presentation.jobs, railcart.cosim.results.report")
    assert _heavy(mods, "matplotlib", "scipy") == []  # the plots and the stability limit import them


def test_subcommand_help_still_shows_the_default_step(capsys):
    from railcart.system import DEFAULT_STEP

    with pytest.raises(SystemExit):
        main(["simulate", "--help"])
    assert f"else {DEFAULT_STEP:g})" in " ".join(capsys.readouterr().out.split())


@pytest.mark.slow  # 2000 signals
def test_find_peaks_finds_the_peaks_scipy_finds():
    from scipy.signal import find_peaks as scipy_find_peaks

    rng = np.random.default_rng(1)
    signals = [np.sin(np.linspace(0, 40, 4001)) * np.exp(-np.linspace(0, 2, 4001)),
               np.r_[0.0, 1.0, 1.0, 1.0, 0.0, 2.0, 2.0, 0.0], np.r_[3.0, 3.0, 1.0, 2.0, 2.0], np.zeros(5),
               np.r_[1.0, 2.0], np.r_[1.0, 2.0, 1.0]]
    for n in range(2000):
        x = rng.normal(size=int(rng.integers(0, 80)))
        signals.append(np.round(np.cumsum(x)) if n % 2 else x)
    for x in signals:
        for prominence in (0.0, 0.05 * np.ptp(x) if x.size else 0.0, 1.0, 3.0):
            expected = scipy_find_peaks(x, prominence=prominence)[0]
            assert np.array_equal(find_peaks(x, prominence), expected), (x, prominence)


@pytest.fixture
def cache(tmp_path, monkeypatch):
    folder = tmp_path / "cache"
    monkeypatch.setenv("RAILCART_CACHE_DIR", str(folder))
    monkeypatch.setattr(stability, "_memory", {})
    return folder / "stability"


def _limit_args(sc):
    d = sc.drives()
    return sc.cart_values(), d["travel"].physics(), d["hoist"].physics()


def test_the_stability_limit_is_computed_once_per_parameter_set(cache, monkeypatch):
    sc = load("paper_start_lifting")
    first = stability.limit(*_limit_args(sc))
    assert first == stability.compute_limit(*_limit_args(sc))
    files = list(cache.glob("*.json"))
    assert len(files) == 1
    assert cache.stat().st_mode & 0o777 == 0o700 and cache.parent.stat().st_mode & 0o777 == 0o700

    def fail(*args, **kw):
        raise AssertionError("computed again")

    monkeypatch.setattr(stability, "compute_limit", fail)
    assert stability.limit(*_limit_args(sc)) == first  # from memory
    monkeypatch.setattr(stability, "_memory", {})
    assert stability.limit(*_limit_args(sc)) == first  # from the file, as a new process would
    other = sc.replace(cart={**sc.cart, "J1": 60.0})
    with pytest.raises(AssertionError, match="computed again"):
        stability.limit(*_limit_args(other))  # another parameter set: another key


def test_a_broken_or_foreign_cache_is_not_used(cache, monkeypatch):
    sc = load("paper_start_lifting")
    good = stability.limit(*_limit_args(sc))
    key = stability.cache_key(*_limit_args(sc))
    entry = cache / f"{key}.json"
    for text in ("{not json", '{"gauss_seidel": -1, "jacobi": 1, "drives": []}', "[]"):
        entry.write_text(text)
        monkeypatch.setattr(stability, "_memory", {})
        assert stability.limit(*_limit_args(sc)) == good  # computed again and written back
        assert json.loads(entry.read_text())["gauss_seidel"] == good.gauss_seidel
    # a folder others may write to is neither read nor written
    entry.write_text(json.dumps({"gauss_seidel": 1.0, "jacobi": 1.0, "drives": []}))
    cache.chmod(0o777)
    monkeypatch.setattr(stability, "_memory", {})
    assert stability.limit(*_limit_args(sc)) == good
    assert json.loads(entry.read_text())["gauss_seidel"] == 1.0  # untouched


@pytest.mark.slow  # a new process
def test_with_a_cached_limit_a_new_process_does_not_import_scipy(cache):
    env = {"RAILCART_CACHE_DIR": str(cache.parent)}
    code = ("from railcart.cosim.engine.master import check_step\n"
            "from railcart.cosim.scenarios.scenario import load\n"
            "print(check_step(load('paper_start_lifting'), 0.05, 'jacobi'))")
    first = _modules_after(code, env)
    assert "scipy.linalg" in first  # computed: scipy is imported for it
    assert list(cache.glob("*.json"))
    again = _modules_after(code, env)
    assert _heavy(again, "scipy") == []
    sc = load("paper_start_lifting")
    assert check_step(sc, 0.05, "jacobi") and check_step(sc, 1e-3, "jacobi") == []
