"""Nothing a user owns is lost (issue 20): every file railcart writes is whole or absent
(railcart.files), no output lands on what the command reads, on another of its outputs or on a
file railcart did not write, and every error a user can cause is one line on stderr. Each test
of a finding failed on 8db4a63 (named in its docstring)."""

from __future__ import annotations

import errno
import os
import shutil
import socket
import subprocess
import threading
import time
import zipfile
from pathlib import Path

import pytest

from railcart import files
from railcart.cli import main
from railcart.files import OutputError

SCENARIO = """
[simulation]
stop_time = 0.01
[motors.travel]
preset = "travel_kloss"
[[schedule]]
name = "start"
at = 0.0
travel = "forward"
"""
#: a study whose every run is invalid (a damping below 0): it runs no FMU and needs no Dask
INVALID_STUDY = """
name = "nothing_runs"
scenario = "full_cycle"
[design]
kind = "monte_carlo"
samples = 2
[parameters]
cart.b2 = { distribution = "normal", mean = -1000.0, std = 1.0 }
"""
STUDY = """
name = "small"
scenario = "full_cycle"
[base.simulation]
stop_time = 0.01
[parameters]
cart.m2 = [5000.0, 20000.0]
"""
RESULT_CSV = "time [s],v_cart [m/s]\n0,0\n0.5,0.25\n1,0.5\n"  # a result as railcart writes it


@pytest.fixture(autouse=True)
def _in_tmp(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)


def _cli(capsys, *argv: str) -> tuple[int, str, str]:
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def _one_error_line(err: str, command: str, *fragments: str) -> str:
    """err is one line `railcart COMMAND: error: ...` holding the fragments, without a traceback."""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"railcart {command}: error: "), err
    assert "Traceback" not in err
    for f in fragments:
        assert str(f) in lines[0], (f, err)
    return lines[0]


@pytest.fixture
def scenario(tmp_path) -> Path:
    path = tmp_path / "mine.toml"
    path.write_text(SCENARIO)
    return path


@pytest.fixture
def no_fmus(tmp_path):
    """A --fmu-dir that does not exist: a command that got as far as the FMUs would build them there."""
    folder = tmp_path / "fmus_never_built"
    yield folder
    assert not folder.exists(), "the command got as far as building the FMUs"


# ---- railcart.files: whole or not at all ------------------------------------------------------
def test_a_failing_writer_leaves_the_old_file_and_no_temporary_one(tmp_path):
    path = tmp_path / "r.csv"
    path.write_text(RESULT_CSV)
    path.chmod(0o640)
    with pytest.raises(OutputError) as info:
        with files.replacing(path) as tmp:
            assert tmp.parent == path.parent and tmp.suffix == ".csv" and tmp.name.startswith(".")
            tmp.write_text("time [s]\n0\n")  # a part of the new file, then the disk is full
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(tmp))
    assert str(info.value) == (f"{path}: cannot be written: No space left on device; the file there is "
                               "unchanged")
    assert path.read_text() == RESULT_CSV and files.temporary_files(tmp_path) == []
    with pytest.raises(KeyError):  # any other error: raised as it is, the old file kept
        with files.replacing(path) as tmp:
            raise KeyError("x")
    assert path.read_text() == RESULT_CSV and files.temporary_files(tmp_path) == []
    files.write_text(path, "time [s]\n1\n")
    assert path.read_text() == "time [s]\n1\n" and path.stat().st_mode & 0o777 == 0o640  # its mode kept
    new = files.write_bytes(tmp_path / "new" / "deeper" / "x.json", b"{}")
    assert new.read_bytes() == b"{}" and files.temporary_files(new.parent) == []


def test_kind_judges_extension_and_content(tmp_path):
    def made(name: str, data: bytes) -> Path:
        (tmp_path / name).write_bytes(data)
        return tmp_path / name

    fmu = tmp_path / "a.fmu"
    with zipfile.ZipFile(fmu, "w") as z:
        z.writestr("modelDescription.xml", "<fmiModelDescription/>")
    assert files.kind(made("r.csv", RESULT_CSV.encode())) == "csv"
    assert files.kind(made("fmpy.csv", b'"time","v"\n0,1\n')) == "csv"
    assert files.kind(made("other.csv", b"a,b\n1,2\n")) is None
    assert files.kind(made("s.json", b'{"scenario": "x", "status": "ok"}')) == "json"
    assert files.kind(made("o.json", b'{"mine": 1}')) is None
    assert files.kind(made("p.png", b"\x89PNG\r\n\x1a\n....")) == "png"
    assert files.kind(made("fake.png", b"not a png")) is None
    assert files.kind(made("mine.toml", SCENARIO.encode())) is None
    assert files.kind(made("toml.csv", SCENARIO.encode())) is None  # a TOML under a result's name
    assert files.kind(fmu) == "fmu" and files.describe(fmu) == "an FMU"
    assert files.describe(tmp_path / "mine.toml").startswith("a TOML file")


# ---- 1. an input is never an output -----------------------------------------------------------
@pytest.mark.parametrize("fmt", ["csv", "mat", "parquet"])
@pytest.mark.parametrize("how", ["same name", "symlink", "hard link", "--overwrite"])
def test_the_scenario_is_never_the_result_file(capsys, scenario, no_fmus, fmt, how):
    """8db4a63: `simulate mine.toml -o mine.toml --format csv` replaced the scenario, exit code 0."""
    target = scenario
    extra = ["--overwrite"] if how == "--overwrite" else []
    if how == "symlink":
        target = scenario.with_name("link.toml")
        target.symlink_to(scenario.name)
    elif how == "hard link":
        target = scenario.with_name("hard.toml")
        os.link(scenario, target)
    code, out, err = _cli(capsys, "simulate", scenario, "-o", target, "--format", fmt, "--fmu-dir", no_fmus,
                          *extra)
    assert code == 1
    _one_error_line(err, "simulate", f"result file {target}: is the scenario being run", "not even with "
                    "--overwrite")
    assert scenario.read_text() == SCENARIO


def test_a_study_is_never_the_output_folder_nor_a_scenario_replaced_by_a_result(capsys, tmp_path, scenario,
                                                                               no_fmus):
    """8db4a63: a study file given as the result file was replaced with exit code 0; as the output
    folder of its own sweep, a traceback."""
    study = tmp_path / "study.toml"
    study.write_text(STUDY)
    code, _, err = _cli(capsys, "simulate", scenario, "-o", study, "--format", "parquet",
                        "--fmu-dir", no_fmus)
    assert code == 1
    _one_error_line(err, "simulate", f"result file {study}: exists and is a TOML file", "--overwrite")
    code, _, err = _cli(capsys, "sweep", study, "-o", study, "--fmu-dir", no_fmus)
    assert code == 1
    _one_error_line(err, "sweep", f"output folder {study}: is the study being run")
    assert study.read_text() == STUDY


def test_an_fmu_is_not_turned_into_a_result(capsys, tmp_path, scenario, no_fmus):
    """8db4a63: `-o copy_of_RailCart.fmu --format parquet` replaced the FMU with Parquet."""
    fmu = tmp_path / "copy_of_RailCart.fmu"
    with zipfile.ZipFile(fmu, "w") as z:
        z.writestr("modelDescription.xml", "<fmiModelDescription/>")
    before = fmu.read_bytes()
    code, _, err = _cli(capsys, "simulate", scenario, "-o", fmu, "--format", "parquet", "--fmu-dir", no_fmus)
    assert code == 1
    _one_error_line(err, "simulate", f"result file {fmu}: exists and is an FMU")
    assert fmu.read_bytes() == before


def test_plot_and_animate_never_write_over_the_result_they_read(capsys, tmp_path):
    """8db4a63: `railcart plot r.csv v_cart -o r.csv` replaced the result with a PNG."""
    result = tmp_path / "r.csv"
    result.write_text(RESULT_CSV)
    code, _, err = _cli(capsys, "plot", result, "v_cart", "-o", result, "--format", "csv")
    assert code == 1
    _one_error_line(err, "plot", f"image {result}: is the result file being plotted")
    mine = tmp_path / "notes.png"
    mine.write_text("my notes, not an image")
    code, _, err = _cli(capsys, "plot", result, "v_cart", "-o", mine)
    assert code == 1
    _one_error_line(err, "plot", f"image {mine}: exists and is a .png file whose content is not PNG")
    assert main(["plot", str(result), "v_cart", "-o", str(mine), "--overwrite"]) == 0
    assert files.kind(mine) == "png" and result.read_text() == RESULT_CSV
    gif = result.with_suffix(".gif")
    gif.write_text("GIF? no")
    capsys.readouterr()
    code, _, err = _cli(capsys, "animate", result)
    assert code == 1
    _one_error_line(err, "animate", f"film {gif}: exists and is a .gif file whose content is not GIF")


def test_bench_checks_its_json_file_before_measuring(capsys, scenario):
    """8db4a63: `railcart bench --json mine.toml` measured for minutes, then replaced the scenario."""
    t0 = time.monotonic()
    code, _, err = _cli(capsys, "bench", "--quick", "--json", scenario)
    assert code == 1 and time.monotonic() - t0 < 10
    _one_error_line(err, "bench", f"--json {scenario}: exists and is a TOML file")
    assert scenario.read_text() == SCENARIO
    bench_json = scenario.with_name("bench.json")
    bench_json.write_text('{"info": {}, "rows": {}}')  # what railcart bench --json writes: replaced
    assert files.kind(bench_json) == "json"


# ---- 2. --summary and the other outputs: one file each, only over railcart's own -----------------
def test_the_summary_is_neither_the_scenario_nor_the_result_file(capsys, tmp_path, scenario, no_fmus):
    """8db4a63: `--summary mine.toml` replaced the scenario with JSON; `-o r.csv --summary r.csv`
    left only the JSON."""
    for extra in ([], ["--overwrite"]):
        code, _, err = _cli(capsys, "simulate", scenario, "--summary", scenario, "--fmu-dir", no_fmus, *extra)
        assert code == 1
        _one_error_line(err, "simulate", f"summary {scenario}: is the scenario being run")
        r = tmp_path / "r.csv"
        code, _, err = _cli(capsys, "simulate", scenario, "-o", r, "--summary", r, "--fmu-dir", no_fmus,
                            *extra)
        assert code == 1
        _one_error_line(err, "simulate", f"summary {r}: is also result file {r}", "needs its own file")
        code, _, err = _cli(capsys, "simulate", scenario, "--plot", "p.png", "--summary", "./p.png",
                            "--fmu-dir", no_fmus, *extra)
        assert code == 1 and "is also" in err
    assert scenario.read_text() == SCENARIO and not (tmp_path / "r.csv").exists()


def test_an_existing_file_is_replaced_only_if_railcart_wrote_it(capsys, tmp_path, scenario, fmu_dir):
    """8db4a63 replaced any file at an output path; now only a result, summary or image railcart
    wrote (or an empty file), unless --overwrite."""
    theirs = tmp_path / "theirs.csv"
    theirs.write_text("a,b\n1,2\n")
    summary = tmp_path / "notes.json"
    summary.write_text('{"my": "notes"}')
    code, _, err = _cli(capsys, "simulate", scenario, "-o", theirs, "--fmu-dir", fmu_dir)
    assert code == 1
    _one_error_line(err, "simulate", f"result file {theirs}: exists and is a CSV file whose first column is "
                    "not time", "--overwrite")
    code, _, err = _cli(capsys, "simulate", scenario, "-o", "r.csv", "--summary", summary,
                        "--fmu-dir", fmu_dir)
    assert code == 1
    _one_error_line(err, "simulate", f"summary {summary}: exists and is a JSON file that is not a summary")
    assert theirs.read_text() == "a,b\n1,2\n" and summary.read_text() == '{"my": "notes"}'
    assert not (tmp_path / "r.csv").exists()  # refused before the run
    assert main(["simulate", str(scenario), "-o", str(theirs), "--summary", str(summary), "--overwrite",
                 "--fmu-dir", str(fmu_dir)]) == 0
    assert files.kind(theirs) == "csv" and files.kind(summary) == "json"
    empty = tmp_path / "empty.mat"
    empty.touch()
    for _ in range(2):  # a result of railcart (the second time), an empty file (the first): replaced
        assert main(["simulate", str(scenario), "-o", str(theirs), "--summary", str(summary), "--fmu-dir",
                     str(fmu_dir)]) == 0
        assert main(["simulate", str(scenario), "-o", str(empty), "--fmu-dir", str(fmu_dir)]) == 0
    assert files.kind(empty) == "mat"


# ---- 3. a full disk: the old file or none, one line ---------------------------------------------
def _enospc(where) -> OSError:
    return OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(where))


def _fake_full_disk(monkeypatch, fmt: str) -> None:
    """The library writer of fmt writes a part of the file, then finds the disk full."""
    def table_writer(table, where, *args, **kw):
        Path(where).write_bytes(b"time [s],v_cart [m/s]\n0,")
        raise _enospc(where)

    def mat_writer(where, data, *args, **kw):
        Path(where).write_bytes(b"MATLAB 5.0 MAT-file")
        raise _enospc(where)

    if fmt == "csv":
        import pyarrow.csv

        monkeypatch.setattr(pyarrow.csv, "write_csv", table_writer)
    elif fmt == "parquet":
        import pyarrow.parquet

        monkeypatch.setattr(pyarrow.parquet, "write_table", table_writer)
    else:
        import scipy.io

        monkeypatch.setattr(scipy.io, "savemat", mat_writer)


@pytest.mark.parametrize("old", [True, False], ids=["old file", "no file"])
@pytest.mark.parametrize("fmt", ["csv", "mat", "parquet"])
def test_a_full_disk_leaves_the_old_result_or_none(capsys, monkeypatch, tmp_path, scenario, fmu_dir, fmt,
                                                    old):
    """8db4a63: a traceback and a truncated result file that looked like a result."""
    path = tmp_path / f"r.{fmt}"
    if old:
        assert main(["simulate", str(scenario), "-o", str(path), "--fmu-dir", str(fmu_dir)]) == 0
        before = path.read_bytes()
    capsys.readouterr()
    _fake_full_disk(monkeypatch, fmt)
    code, _, err = _cli(capsys, "simulate", scenario, "-o", path, "--fmu-dir", fmu_dir)
    assert code == 1
    left = "the file there is unchanged" if old else "no file was left there"
    _one_error_line(err, "simulate", f"{path}: cannot be written: No space left on device; {left}")
    assert (path.read_bytes() == before) if old else not path.exists()
    assert files.temporary_files(tmp_path) == []


def test_a_full_disk_while_a_study_records_its_runs_is_one_line(capsys, monkeypatch, tmp_path):
    """8db4a63: a traceback from the Parquet writer of runs.parquet."""
    study = tmp_path / "nothing.toml"
    study.write_text(INVALID_STUDY)
    _fake_full_disk(monkeypatch, "parquet")
    code, _, err = _cli(capsys, "sweep", study, "-o", tmp_path / "out", "--fmu-dir", tmp_path / "no_fmus")
    assert code == 1
    _one_error_line(err, "sweep", "runs.parquet/part-", "cannot be written: No space left on device",
                    "run again when the same command is repeated")
    assert list((tmp_path / "out" / "runs.parquet").iterdir()) == []


def test_a_plot_that_fails_after_the_runs_are_safe_is_a_warning(capsys, monkeypatch, tmp_path):
    """8db4a63: with the runs recorded, the PNG writer's traceback and exit code 1."""
    from railcart.study import plots

    def full(*args, **kw):  # as matplotlib's PNG writer on a full disk
        raise _enospc(tmp_path / "out" / "histograms.png")

    monkeypatch.setattr(plots, "make", full)
    study = tmp_path / "nothing.toml"
    study.write_text(INVALID_STUDY)
    code, out, err = _cli(capsys, "sweep", study, "-o", tmp_path / "out", "--fmu-dir", tmp_path / "no_fmus")
    assert code == 0, err
    assert "warning: the plots were not all written" in out and "No space left on device" in out
    assert (tmp_path / "out" / "summary.json").is_file() and "Traceback" not in out + err


@pytest.fixture
def small_disk(tmp_path):
    """A 64 kB tmpfs (as root, where mount is permitted; else the test is skipped: the fakes above
    cover the same on every machine)."""
    disk = tmp_path / "disk"
    disk.mkdir()
    if os.geteuid() != 0 or shutil.which("mount") is None:
        pytest.skip("mounting a small tmpfs needs root")
    done = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=64k", "tmpfs", str(disk)], capture_output=True)
    if done.returncode:
        pytest.skip(f"mount -t tmpfs is not permitted here: {done.stderr.decode().strip()}")
    try:
        yield disk
    finally:
        subprocess.run(["umount", "-l", str(disk)], check=False)


def _fill(disk: Path, leave: int) -> None:
    """Leave about `leave` bytes free on disk."""
    st = os.statvfs(disk)
    free = st.f_bavail * st.f_frsize
    (disk / "filler").write_bytes(b"\0" * max(0, free - leave))


@pytest.mark.parametrize("fmt", ["csv", "mat"])
def test_a_real_full_disk_keeps_the_old_result(capsys, small_disk, scenario, fmu_dir, fmt):
    """8db4a63: 0-byte (or truncated) result files and a traceback on a full disk."""
    path = small_disk / f"r.{fmt}"
    old = RESULT_CSV.encode() if fmt == "csv" else None
    if old:
        path.write_bytes(old)
    _fill(small_disk, 4096)
    long_run = scenario.with_name("long.toml")
    long_run.write_text(SCENARIO.replace("stop_time = 0.01", "stop_time = 0.5"))
    code, _, err = _cli(capsys, "simulate", long_run, "-o", path, "--fmu-dir", fmu_dir)
    assert code == 1
    _one_error_line(err, "simulate", f"{path}: cannot be written: No space left on device")
    assert (path.read_bytes() == old) if old else not path.exists()
    assert files.temporary_files(small_disk) == []


def test_a_real_full_disk_when_a_study_starts_is_one_line(capsys, small_disk, tmp_path):
    """8db4a63: the traceback of study.json's writer."""
    study = tmp_path / "nothing.toml"
    study.write_text(INVALID_STUDY)
    _fill(small_disk, 0)
    code, _, err = _cli(capsys, "sweep", study, "-o", small_disk / "study", "--fmu-dir", tmp_path / "no_fmus")
    assert code == 1
    _one_error_line(err, "sweep", f"{small_disk / 'study' / 'study.json'}: cannot be written: No space left")


# ---- 4. no traceback for what a user can do ---------------------------------------------------
@pytest.mark.parametrize("command", ["simulate", "sweep", "error", "demo", "verify"])
def test_an_output_under_a_regular_file_is_one_line(capsys, tmp_path, scenario, no_fmus, command):
    """8db4a63: tracebacks (NotADirectoryError, FileExistsError) for simulate, sweep and error."""
    notes = tmp_path / "notes.txt"
    notes.write_text("mine")
    study = tmp_path / "study.toml"
    study.write_text(STUDY)
    argv = {"simulate": ["simulate", scenario, "-o", notes / "r.csv"],
            "sweep": ["sweep", study, "-o", notes / "study"],
            "error": ["error", scenario, "-o", notes / "sub", "--steps", "1", "--stop-time", "0.01"],
            "demo": ["demo", "-o", notes / "out"], "verify": ["verify", "-o", notes / "out"]}[command]
    code, _, err = _cli(capsys, *argv, "--fmu-dir", no_fmus)
    assert code == 1
    _one_error_line(err, command, f"cannot be created: {notes} is a file, not a folder")
    assert notes.read_text() == "mine"


@pytest.mark.parametrize("command", ["simulate", "sweep"])
def test_a_deeply_nested_toml_is_one_line(capsys, tmp_path, no_fmus, command):
    """8db4a63: RecursionError's traceback (tomllib recurses per level of a nested array)."""
    path = tmp_path / "deep.toml"
    path.write_text("x = " + "[" * 5000 + "]" * 5000 + "\n")
    code, _, err = _cli(capsys, command, path, "--fmu-dir", no_fmus)
    assert code == 1
    _one_error_line(err, command, f"{path}: cannot be read: its arrays or tables are nested too deeply")
    code = main([command, str(path), "--fmu-dir", str(no_fmus), "--debug"])  # --debug: the traceback too
    err = capsys.readouterr().err
    last = err.strip().splitlines()[-1]
    assert code == 1 and "Traceback" in err and last.startswith(f"railcart {command}: error: ")


def test_an_unforeseen_error_is_one_line_that_says_how_to_see_more(capsys, monkeypatch, scenario):
    from railcart.cosim.presentation import jobs

    def boom(*args, **kw):
        raise RuntimeError("boom\nsecond line")

    monkeypatch.setattr(jobs, "simulate", boom)
    code, _, err = _cli(capsys, "simulate", scenario)
    assert code == 1
    _one_error_line(err, "simulate", "RuntimeError: boom second line", "--debug shows where")


class _Silent:
    """A TCP server that accepts and says nothing (a firewall's proxy, a stuck process)."""

    def __init__(self, answer: bytes | None = None):
        self.sock = socket.create_server(("127.0.0.1", 0))
        self.address = f"tcp://127.0.0.1:{self.sock.getsockname()[1]}"
        self.answer, self.conns = answer, []
        threading.Thread(target=self._serve, daemon=True).start()

    def _serve(self):
        while True:
            try:
                conn, _ = self.sock.accept()
            except OSError:
                return
            self.conns.append(conn)
            if self.answer:
                conn.sendall(self.answer)

    def close(self):
        self.sock.close()
        for c in self.conns:
            c.close()


@pytest.mark.parametrize("kind", ["refused", "silent", "another server"])
def test_an_unreachable_scheduler_fails_fast_with_one_line(capsys, tmp_path, fmu_dir, kind):
    """8db4a63: a traceback after 30 s (and, where something else answers, a MemoryError)."""
    server = None
    if kind == "refused":
        with socket.create_server(("127.0.0.1", 0)) as s:
            address = f"tcp://127.0.0.1:{s.getsockname()[1]}"  # closed again: nothing listens there
    else:
        server = _Silent(b"HTTP/1.1 400 Bad Request\r\n\r\n" if kind == "another server" else None)
        address = server.address
    study = tmp_path / "study.toml"
    study.write_text(STUDY)
    t0 = time.monotonic()
    try:
        code, _, err = _cli(capsys, "sweep", study, "--scheduler", address, "-o", tmp_path / "out",
                            "--fmu-dir", fmu_dir)
    finally:
        if server:
            server.close()
    elapsed = time.monotonic() - t0
    assert code == 1 and elapsed < 15, elapsed
    why = {"refused": "cannot be reached: Connection refused", "silent": "no Dask scheduler answers there",
           "another server": "something answers there, but not a Dask scheduler"}[kind]
    _one_error_line(err, "sweep", f"scheduler {address}: {why}")
    assert not (tmp_path / "out").exists()  # nothing written before the scheduler answered


# ---- 7. a run's failure on stderr ---------------------------------------------------------------
def test_a_failed_run_is_reported_on_stderr(capsys, tmp_path, fmu_dir):
    """8db4a63 printed the FMU's message (rope run out) on stdout only, and nothing on stderr."""
    path = tmp_path / "lowering.toml"
    path.write_text(SCENARIO.replace("stop_time = 0.01", "stop_time = 2.0")
                    .replace('preset = "travel_kloss"', 'preset = "travel_kloss"\n[motors.hoist]\n'
                             'preset = "hoist_kloss"\n[cart]\nL = 11.99')
                    .replace('travel = "forward"', 'travel = "forward"\nhoist = "lower"'))
    code, out, err = _cli(capsys, "simulate", path, "-o", tmp_path / "r.csv", "--fmu-dir", fmu_dir)
    assert code == 1
    _one_error_line(err, "simulate", "lowering: the run failed at t = ", "rope length reached l_max",
                    f"are in {tmp_path / 'r.csv'}")
    assert "l_max" not in out and "the run stopped early" in out


def test_each_result_format_writes_the_file_named_and_nothing_beside_it(tmp_path):
    """Through the temporary file: `-o r.MAT` is r.MAT (scipy's savemat would add .mat)."""
    from railcart.cosim.results import formats, result
    from railcart.cosim.results.result import Result, table_from_columns

    res = Result(table_from_columns({"time": [0.0, 1.0], "v_cart": [0.0, 0.5]}), "r", "gauss-seidel", 1.0,
                 units={"time": "s", "v_cart": "m/s"})
    for name in ("r.csv", "r.MAT", "r.parquet", "r.pq"):
        path = formats.write(res, tmp_path / name)
        assert sorted(p.name for p in tmp_path.iterdir()) == [name]
        assert list(result.read(path)["v_cart"]) == [0.0, 0.5] and files.kind(path) is not None
        path.unlink()
