"""What a user of fmpy and cosim-cli expects of a run (railcart simulate --timeout, --progress json,
--fmi-logging) and what `railcart build` says without a C compiler (issue 18, items 5 and 6)."""

from __future__ import annotations

import io
import json
import re
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest

from railcart.cosim import load, run
from railcart.cosim.engine import fmus as fmus_mod
from railcart.cosim.engine import watch
from railcart.cosim.scenarios.scenario import Scenario
from railcart.cosim.scenarios.settings import apply


def _cli(*args: str, timeout: float = 300) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "railcart", *args], capture_output=True, text=True,
                          timeout=timeout)


def _rows(path: Path) -> np.ndarray:
    return np.genfromtxt(path, delimiter=",", names=True)


def _progress_lines(stderr: str) -> list[dict]:
    return [json.loads(line) for line in stderr.splitlines() if line.startswith("{")]


def _check_progress(lines: list[dict], stop_time: float) -> None:
    """Every line a run's progress object; t, fraction and rows never decrease; the last says done."""
    assert len(lines) >= 2, lines
    assert lines[0]["fraction"] == 0.0 and lines[0]["t"] == 0.0
    for a, b in zip(lines, lines[1:]):
        assert b["fraction"] >= a["fraction"] and b["t"] >= a["t"] and b["rows"] >= a["rows"], (a, b)
        assert b["wall"] >= a["wall"]
    for line in lines:
        assert line["progress"] == "run" and line["stop_time"] == stop_time
        assert line["fraction"] == pytest.approx(line["t"] / stop_time, abs=1e-6)
    assert lines[-1]["done"] is True and all("done" not in line for line in lines[:-1])


# ---- --timeout ---------------------------------------------------------------------------------
def test_a_slow_run_is_stopped_by_its_timeout_with_the_rows_so_far_and_exit_124(fmu_dir, tmp_path):
    """scipy's Radau (solver 1) on the full cycle: 25 s simulated take minutes; --timeout 4 stops it
    after 4 s of wall time (the FMUs' loading included; between two C stream calls, which it keeps
    short), the CSV has the rows up to then, the last line says where, the exit status is 124; the
    JSON progress ends in status timeout."""
    out = tmp_path / "run.csv"
    res = _cli("simulate", "full_cycle", "--set", "solver=1", "--timeout", "4", "--progress", "json",
               "--fmu-dir", str(fmu_dir), "-o", str(out))
    assert res.returncode == 124, res.stderr
    last = res.stderr.strip().splitlines()[-1]
    m = re.fullmatch(r"railcart simulate: run stopped by --timeout 4 s at t = ([0-9.]+) s of 25 s "
                     r"\(wall ([0-9.]+) s\); the (\d+) rows up to then are in (.+)", last)
    assert m, last
    t, wall, n = float(m[1]), float(m[2]), int(m[3])
    assert m[4] == str(out) and 4.0 <= wall <= 5.5 and 0.0 < t < 25.0
    rows = _rows(out)
    assert len(rows) == n > 10
    assert np.all(np.diff(rows["time"]) > 0) and t - 0.0015 <= rows["time"][-1] <= t
    assert np.all(np.isfinite(rows["v_cart"]))
    lines = _progress_lines(res.stderr)
    _check_progress(lines, 25.0)
    assert lines[-1]["status"] == "timeout" and lines[-1]["t"] == pytest.approx(t, abs=1e-6)
    assert lines[-1]["rows"] == n and lines[-1]["fraction"] < 1


def test_the_timeout_of_the_python_stream_terminates_and_frees_every_fmu(fmu_dir, monkeypatch):
    """The same limit in the master's Python loop (RAILCART_STREAM=python): status timeout, the
    message, the rows so far; each FMU terminated (it was initialized) and freed."""
    closed = []
    close = fmus_mod.Instance.close

    def spy(self):
        closed.append((self.name, self.live, self.stepping))
        close(self)
        assert not self.live
    monkeypatch.setattr(fmus_mod.Instance, "close", spy)
    sc = apply(load("full_cycle"), ["solver=1"])
    res = run(sc, fmu_dir=fmu_dir, timeout=4.0, stream="python", progress=False)
    assert res.status == "timeout" and not res.ok
    assert re.fullmatch(r"run stopped by --timeout 4 s at t = [0-9.]+ s of 25 s \(wall [45]\.\d s\)",
                        res.message), res.message
    assert 0 < res.t_end < 25 and len(res) > 5
    assert sorted(closed) == [("cart", True, True), ("hoist", True, True), ("travel", True, True)]


def test_a_bad_timeout_is_refused_before_anything_runs(tmp_path):
    res = _cli("simulate", "paper_start_lifting", "--timeout", "0", "--fmu-dir", str(tmp_path / "none"))
    assert res.returncode == 2 and "--timeout: '0' must be a finite number > 0" in res.stderr
    with pytest.raises(ValueError, match="timeout = -1 s: must be a finite number of seconds > 0"):
        run(load("paper_start_lifting"), timeout=-1, fmu_dir=tmp_path / "none", build=False)


# ---- --progress json ----------------------------------------------------------------------------
def test_progress_json_lines_parse_and_rise_to_one(fmu_dir, tmp_path):
    out = tmp_path / "run.csv"
    res = _cli("simulate", "paper_start_lifting", "--stop-time", "5", "--progress", "json",
               "--fmu-dir", str(fmu_dir), "-o", str(out))
    assert res.returncode == 0, res.stderr
    assert all(line.startswith("{") for line in res.stderr.splitlines()), res.stderr  # nothing else
    lines = _progress_lines(res.stderr)
    _check_progress(lines, 5.0)
    assert lines[-1] == {**lines[-1], "status": "ok", "t": 5.0, "fraction": 1.0, "rows": len(_rows(out))}
    assert "{" not in res.stdout


def test_json_lines_come_at_most_every_percent_or_half_second(monkeypatch):
    """A watch fed 10,000 small updates (a fake clock, 1 ms of wall time each): a line per 1 % of the
    run or per 0.5 s, never more often; the C stream's calls sized to 0.1 s at the measured rate and
    to the time left before the limit."""
    clock = [0.0]
    monkeypatch.setattr(watch.time, "perf_counter", lambda: clock[0])
    out = io.StringIO()
    w = watch.Watch(10.0, 1e-3, "x", json_stream=out, timeout=9.0, started=0.0)
    w.start()
    assert w.chunk() == 1  # no rate yet
    for _ in range(10_000):
        clock[0] += 1e-3
        w.update(1e-3)
    # 1 step per ms of wall time: 0.1 s is 100 steps; 9 s limit, 10 s spent: none left but one
    assert w.chunk() == 1
    w.timeout = 20.0
    assert w.chunk() == 100
    w.close("ok")
    lines = [json.loads(line) for line in out.getvalue().splitlines()]
    assert 90 <= len(lines) <= 103
    for a, b in zip(lines[:-2], lines[1:-1]):
        assert b["fraction"] - a["fraction"] >= 0.01 - 1e-9 or b["wall"] - a["wall"] >= 0.5 - 1e-9, (a, b)
    with pytest.raises(watch.RunTimeout, match=r"stopped by --timeout 20 s at t = 10 s of 10 s \(wall 20\.0"):
        clock[0] = 20.0
        w.check()


# ---- --fmi-logging ------------------------------------------------------------------------------
@pytest.mark.parametrize("build", ["pythonfmu", "standalone"])
def test_fmi_logging_shows_the_message_of_a_refused_parameter(fmu_dir, build, monkeypatch):
    """m2 = -1 kg past the scenario's check (patched in): the cart's fmi2Error message, once, as
    [cart] logStatusError: ...; no complaint of a call out of order (no fmi2Terminate after an
    error or in initialization mode)."""
    given = Scenario.fmu_parameters
    monkeypatch.setattr(Scenario, "fmu_parameters", lambda self: {**given(self), "m2": -1.0})
    log = io.StringIO()
    res = run(load("paper_start_lifting"), fmu_dir=fmu_dir, stop_time=0.1, fmus=build, fmi_logging=[],
              fmi_log=log)
    assert res.status == "failed" and "m2 = -1.0 kg" in res.message
    assert log.getvalue().splitlines() == [
        "[cart] logStatusError: parameter m2 = -1.0 kg is outside its range [1, 1e+06] kg: must be >= 1"]


@pytest.mark.parametrize("build", ["pythonfmu", "standalone"])
def test_fmi_logging_of_a_normal_run_by_category(fmu_dir, tmp_path, build):
    base = ("simulate", "paper_start_lifting", "--stop-time", "0.5", "--fmus", build,
            "--fmu-dir", str(fmu_dir), "-o", str(tmp_path / "run.csv"))
    events = _cli(*base, "--fmi-logging", "logEvents")
    assert events.returncode == 0, events.stderr
    lines = events.stderr.splitlines()
    assert lines and all(line.startswith("[cart] logEvents: t = ") for line in lines), lines
    everything = _cli(*base, "--fmi-logging", "--fmi-log", str(tmp_path / "fmi.log"))
    assert everything.returncode == 0 and everything.stderr == ""
    text = (tmp_path / "fmi.log").read_text().splitlines()
    assert set(lines) <= set(text)
    if build == "pythonfmu":  # the Python slave says which characteristic it evaluates (at fmi2OK)
        assert any(line.startswith("[travel] logAll: ") for line in text) and \
            any(line.startswith("[hoist] logAll: ") for line in text)
    plain = _cli(*base)
    assert plain.returncode == 0 and plain.stderr == ""  # no logging output without the option


def test_an_unknown_log_category_is_named_with_the_fmus_own(fmu_dir, tmp_path):
    res = _cli("simulate", "paper_start_lifting", "--fmi-logging", "logEvents,logEverything",
               "--fmu-dir", str(fmu_dir), "-o", str(tmp_path / "run.csv"))
    assert res.returncode == 1 and not (tmp_path / "run.csv").exists()
    assert res.stderr.strip() == (
        "railcart simulate: error: --fmi-logging: no log category 'logEverything' in the FMUs; theirs: "
        "logStatusWarning, logStatusDiscard, logStatusError, logStatusFatal, logAll, logEvents")


# ---- railcart build without a C compiler -------------------------------------------------------
def test_without_a_c_compiler_the_build_says_each_reason_once_and_names_the_slow_fmu_last(tmp_path,
                                                                                          monkeypatch):
    import shutil

    from railcart.fmi import builder

    real = shutil.which

    def which(name, *a, **k):
        return None if "gcc" in Path(str(name)).name or Path(str(name)).name == "cc" else real(name, *a, **k)
    monkeypatch.setattr(shutil, "which", which)
    monkeypatch.delenv("CC", raising=False)
    lines: list[str] = []
    builder.build_all(tmp_path, log=lines.append)
    assert len(lines) == len(set(lines)), lines
    text = "\n".join(lines)
    for reason in ("gcc is not on PATH", "plain binary", "fmi2Error statuses", "no standalone FMUs",
                   "in Python"):
        assert text.count(reason) == 1, (reason, text)
    factor, T, slow, fast = builder.NO_COMPILER_SLOWDOWN
    assert factor > 1 and slow > fast > 0 and T > 0
    assert lines[-1] == (f"{tmp_path / 'RailCart.fmu'}: no C compiler, the FMU integrates with scipy's "
                         f"Radau: about {factor:.0f} x slower per step than with gcc (measured on {T:g} s of "
                         f"simulated time: {slow:.0f} s vs {fast:.2g} s of stepping; benchmarks/RESULTS.md)")
    with zipfile.ZipFile(tmp_path / "RailCart.fmu") as z:  # the degraded file is the one named
        names = z.namelist()
    assert "binaries/linux64/RailCart.so" in names and "binaries/linux64/RailCart_pythonfmu.so" not in names
    assert not any(n.endswith(".so") and "railcart_cart_" in n for n in names)
    assert not (tmp_path / "standalone").exists()
    results = (Path(__file__).resolve().parents[1] / "benchmarks" / "RESULTS.md").read_text()
    assert "bench_no_compiler.py" in results
    # a run of it on a machine without a compiler (a PATH of this Python's folder only, an empty cache)
    # says so once, among the run's notes: the FMU's warning, shown without --fmi-logging too
    import os
    import subprocess
    import sys

    env = {**os.environ, "PATH": str(Path(sys.executable).parent),
           "RAILCART_CACHE_DIR": str(tmp_path / "cache")}
    env.pop("CC", None)
    out = subprocess.run([Path(sys.executable).parent / "railcart", "simulate", "paper_start_lifting",
                          "--stop-time", "0.005", "--fmu-dir", str(tmp_path), "-o", str(tmp_path / "r.csv")],
                         env=env, capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    warned = [line for line in out.stdout.splitlines() if "FMU warning: [cart] solver = 0:" in line]
    assert len(warned) == 1 and warned[0].endswith("using solver = 1 (scipy Radau) instead"), out.stdout


# ---- railcart sweep: a timeout per run, JSON lines per finished run -----------------------------
TIMED_STUDY = """
name = "timed"
scenario = "paper_start_lifting"
[base.simulation]
stop_time = 6.0
[parameters]
cart.solver = [0, 1]
"""


def test_a_study_records_a_run_past_its_timeout_as_failed_and_goes_on(fmu_dir, tmp_path):
    """solver 0 (C) takes well under a second for 6 s, solver 1 (scipy's Radau) about a minute:
    with --timeout 5 the second is recorded as failed with where it stopped, the first as ok."""
    import pandas as pd

    path = tmp_path / "timed.toml"
    path.write_text(TIMED_STUDY)
    out = tmp_path / "study"
    res = _cli("sweep", str(path), "--workers", "1", "--timeout", "5", "--progress", "json", "--no-plots",
               "--fmu-dir", str(fmu_dir), "-o", str(out), timeout=600)
    assert res.returncode == 0, res.stderr
    df = pd.read_parquet(out / "runs.parquet").set_index("run").sort_index()
    assert list(df["status"]) == ["ok", "failed"], df[["status", "message"]]
    assert re.fullmatch(r"run stopped by --timeout 5 s at t = [0-9.]+ s of 6 s \(wall [5-6]\.\d s\)",
                        df["message"][1]), df["message"][1]
    assert 0 < df["t_end"][1] < 6 and df["t_end"][0] == 6
    lines = _progress_lines(res.stderr)
    assert [line.get("run") for line in lines[:-1]] == [0, 1]  # solver 0 finishes first
    assert [(line["done"], line["total"], line["failed"]) for line in lines] == \
        [(1, 2, 0), (2, 2, 1), (2, 2, 1)]
    assert [line["status"] for line in lines[:-1]] == ["ok", "failed"]
    assert lines[-1]["end"] is True and all(line["progress"] == "study" for line in lines)
