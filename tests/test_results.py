"""Result files other tools read (issue 18, items 1, 2 and 5): `-o r.mat` in the Modelica/Dymola
layout (DyMat reads every signal equal to the CSV), such files of other tools read back, the
column-vector MAT under --format matlab, several -o in one run, a CSV of plain names that drives
`fmpy simulate --input-file` as the master drove the cart, the extension and --format agreeing,
`railcart plot` without binary bytes, `railcart error` in percent with a true verdict, a Sobol
study of a sample count that is no power of two, and a summary with --outputs."""

from __future__ import annotations

import contextlib
import io
import json
import math
from pathlib import Path

import numpy as np
import pytest

from railcart import files
from railcart.cli import main
from railcart.cosim.judge.error import TOLERANCE, Point, Sweep
from railcart.cosim.results import formats, result
from railcart.cosim.results.result import Result, table_from_columns

DATA = Path(__file__).resolve().parent / "data"
FIXTURE = DATA / "modelica_result.mat"  # made by tests/data/make_modelica_result.py (its docstring: how)
STOP = "0.2"  # s: the start transient of the paper's case


@pytest.fixture(autouse=True)
def _in_tmp(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)


def _cli(*argv) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main([str(a) for a in argv])
    return code, out.getvalue(), err.getvalue()


def _small() -> Result:
    t = np.linspace(0.0, 1.0, 11)
    return Result(table_from_columns({"time": t, "q[4]": t**2, "v_cart": 2 * t, "travel.M": np.sin(t)}),
                  "small", "gauss-seidel", 0.1,
                  units={"time": "s", "q[4]": "m", "v_cart": "m/s", "travel.M": "N.m"},
                  parameters={"cart.m2": (10000.0, "kg", "payload mass")})


# ---- 1. the Modelica/Dymola result layout -------------------------------------------------------
def test_a_mat_result_is_the_modelica_layout_dymat_reads_equal_to_the_csv(fmu_dir):
    """`-o r.csv -o r.mat` in one run: DyMat (Dymola's and OpenModelica's reader) finds every signal
    of the CSV, equal to the bit, with the unit at the end of its description, and the run's
    parameters in data_1; result.read gives the same table back."""
    DyMat = pytest.importorskip("DyMat")
    from scipy.io import loadmat

    code, out, err = _cli("simulate", "paper_start_lifting", "--fmu-dir", fmu_dir, "--stop-time", STOP,
                          "--set", "m2=5000", "-o", "r.csv", "-o", "r.mat")
    assert code == 0, err
    assert "wrote r.csv" in out and "wrote r.mat" in out
    csv = result.read("r.csv")
    m = loadmat("r.mat", chars_as_strings=False)
    assert [k for k in m if not k.startswith("__")] == ["Aclass", "name", "description", "dataInfo", "data_1",
                                                        "data_2"]
    assert ["".join(r).rstrip() for r in m["Aclass"]] == ["Atrajectory", "1.1", "", "binTrans"]
    assert Path("r.mat").read_bytes()[:4] == (51).to_bytes(4, "little")  # MATLAB v4, text: as OMC writes
    d = DyMat.DyMatFile("r.mat")
    signals = [n for n in csv.names if n != "time"]
    assert set(signals) <= set(d.names())
    for name in signals:
        assert np.array_equal(d[name], csv[name]), name
        assert np.array_equal(d.abscissa(name, valuesOnly=True), csv.time), name
    assert d.description("v_cart") == "cart velocity dq4 [m/s]"
    assert d.description("q[4]").endswith("[m]") and d.description("travel.M").endswith("[N.m]")
    assert d.block("cart.m2") == 1 and list(d["cart.m2"]) == [5000.0, 5000.0]
    assert d.description("cart.m2").endswith("[kg]")
    back = result.read("r.mat")
    assert back.names == csv.names and back.units["travel.M"] == "N.m"
    assert all(u == csv.units[n] for n, u in back.units.items() if u), (back.units, csv.units)
    assert all(np.array_equal(back[n], csv[n]) for n in csv.names)
    assert back.parameters["cart.m2"][:2] == (5000.0, "kg")
    assert files.kind("r.mat") == "mat"  # railcart's own: a second run may replace it


def test_a_modelica_result_of_another_tool_is_read_and_plotted():
    """The checked-in file in OpenModelica's/OMSimulator's layout (written byte by byte, not by
    railcart): signals with units from the descriptions (a display unit after '|' dropped), a
    negated alias, der(), parameters from data_1; `railcart plot` lists and draws it."""
    res = result.read(FIXTURE)
    cart = "RailCartSystem.cart."
    assert res.names == ("time", cart + "v_cart", cart + "q[4]", cart + "v_back", f"der({cart}q[4])")
    assert np.allclose(res.time, np.linspace(0, 1, 6))
    assert np.array_equal(res[cart + "v_back"], -res[cart + "v_cart"])
    assert res.units[cart + "v_cart"] == "m/s" and res.units[cart + "q[4]"] == "m"
    assert res.parameters == {cart + "m2": (10000.0, "kg", "payload mass"),
                              cart + "L": (6.0, "m", "initial rope length")}
    assert files.kind(FIXTURE) == "mat"
    code, out, err = _cli("plot", FIXTURE)
    assert code == 0, err
    assert f"  {cart}v_cart [m/s]" in out and f"  {cart}m2 = 10000 kg" in out
    code, out, err = _cli("plot", FIXTURE, f"{cart}v_*", "-o", "p.png")
    assert code == 0, err
    assert Path("p.png").read_bytes()[:4] == b"\x89PNG"


def test_the_column_vector_mat_stays_available_as_format_matlab(tmp_path):
    res = _small()
    path = res.write(tmp_path / "m.mat", "matlab")
    assert path.read_bytes()[:10] == b"MATLAB 5.0"
    from scipy.io import loadmat

    m = loadmat(path)
    assert np.array_equal(m["q_4"][:, 0], res["q[4]"])
    assert np.array_equal(m["travel_M"][:, 0], res["travel.M"])
    back = result.read(path)  # by its content
    assert back.names == res.names and back.units == res.units
    assert formats.format_of("x.mat") == "mat" and formats.format_of("x.mat", "matlab") == "matlab"


# ---- 5. the extension and the format agree ------------------------------------------------------
@pytest.mark.parametrize("path,fmt", [("x.csv", "mat"), ("x.mat", "csv"), ("x.parquet", "matlab"),
                                      ("x.csv", "parquet")])
def test_an_extension_that_is_not_the_formats_is_refused(tmp_path, path, fmt):
    """`-o x.csv --format mat` wrote MAT under .csv; now refused before anything runs."""
    never = tmp_path / "fmus_never_built"
    code, _, err = _cli("simulate", "paper_start_lifting", "--fmu-dir", never, "-o", path, "--format", fmt)
    assert code == 1 and "the extension and the format must agree" in err and path in err, err
    assert not Path(path).exists() and not never.exists()


def test_several_outputs_each_in_the_format_of_its_extension_are_checked_first(tmp_path):
    never = tmp_path / "fmus_never_built"
    Path("notes.parquet").write_text("mine\n")
    code, _, err = _cli("simulate", "paper_start_lifting", "--fmu-dir", never, "-o", "r.csv",
                        "-o", "notes.parquet")
    assert code == 1 and "notes.parquet" in err and not Path("r.csv").exists() and not never.exists()
    code, _, err = _cli("simulate", "paper_start_lifting", "--fmu-dir", never, "-o", "r.csv", "-o", "r.csv")
    assert code == 1 and "each output of a command needs its own file" in err


# ---- 2. a CSV other tools read back -------------------------------------------------------------
def test_the_csv_header_is_plain_names_and_csv_units_gives_name_unit(tmp_path):
    res = _small()
    plain = res.write(tmp_path / "plain.csv")
    assert plain.read_text().splitlines()[0] == '"time","q[4]","v_cart","travel.M"'
    united = res.write(tmp_path / "units.csv", csv_units=True)
    assert united.read_text().splitlines()[0] == '"time [s]","q[4] [m]","v_cart [m/s]","travel.M [N.m]"'
    for path in (plain, united):  # both read back with their units, both railcart's own
        back = result.read(path)
        assert back.names == res.names and back.units == res.units, path
        assert all(np.array_equal(back[n], res[n]) for n in res.names)
        assert files.kind(path) == "csv"
    old = tmp_path / "old.csv"  # a file of an earlier railcart
    old.write_text("time [s],v_cart [m/s],brake_holding\n0,0,1\n1,0.5,0\n")
    back = result.read(old)
    assert back.names == ("time", "v_cart", "brake_holding") and back.units["v_cart"] == "m/s"
    assert files.kind(old) == "csv"


def test_csv_units_on_the_command_line(fmu_dir):
    code, _, err = _cli("simulate", "paper_start_lifting", "--fmu-dir", fmu_dir, "--stop-time", "0.01",
                        "--outputs", "v_cart", "-o", "u.csv", "--csv-units", "-o", "p.csv")
    assert code == 0, err
    assert Path("u.csv").read_text().splitlines()[0] == '"time [s]","v_cart [m/s]"'
    assert Path("p.csv").read_text().splitlines()[0] == '"time [s]","v_cart [m/s]"'  # one flag, every CSV
    code, _, err = _cli("simulate", "paper_start_lifting", "--fmu-dir", fmu_dir, "--stop-time", "0.01",
                        "--outputs", "v_cart", "-o", "p.csv")
    assert code == 0, err
    assert Path("p.csv").read_text().splitlines()[0] == '"time","v_cart"'


def test_a_csv_of_the_inputs_drives_fmpy_simulate_as_the_master_drove_the_cart(fmu_dir, railcart_fmu):
    """`railcart simulate --outputs M1,M2,M1st,M2st` writes an input file of `fmpy simulate`:
    fmpy applies all of it and the cart moves as in the master (the tolerances of the
    examples/inputs comparison, tests/test_demo.py)."""
    from fmpy import simulate_fmu
    from fmpy.util import read_csv

    code, _, err = _cli("simulate", "paper_start_lifting", "--fmu-dir", fmu_dir, "--stop-time", "2",
                        "--outputs", "M1,M2,M1st,M2st", "-o", "inputs.csv")
    assert code == 0, err
    code, _, err = _cli("simulate", "paper_start_lifting", "--fmu-dir", fmu_dir, "--stop-time", "2",
                        "-o", "master.csv")
    assert code == 0, err
    inputs = read_csv("inputs.csv")
    assert inputs.dtype.names == ("time", "M1", "M2", "M1st", "M2st")
    f = simulate_fmu(str(railcart_fmu), input=inputs, stop_time=2.0, output_interval=1e-3,
                     output=["q[4]", "v_cart", "swing_deg", "rope_length", "M_coupling"])
    master = result.read("master.csv")
    idx = np.searchsorted(master.time, f["time"] - 1e-9)
    assert np.allclose(master.time[idx], f["time"], atol=1e-9)
    tol = {"q[4]": 0.002, "v_cart": 0.005, "swing_deg": 0.005, "rope_length": 0.002, "M_coupling": 0.05}
    for name, rel in tol.items():
        ref = master[name][idx]
        err = np.max(np.abs(f[name] - ref)) / np.ptp(ref)
        assert err < rel, (name, err)
    assert f["q[4]"][-1] > 0.05 and f["v_cart"][-1] > 0.05  # the cart moved


# ---- 5. railcart plot prints no binary bytes ----------------------------------------------------
def test_plot_of_a_binary_file_under_csv_prints_no_binary_bytes(tmp_path):
    res = _small()
    for name, fmt in (("m.csv", "mat"), ("p.csv", "parquet"), ("v5.csv", "matlab")):
        binary = res.write(tmp_path / name.replace(".csv", {"mat": ".mat", "parquet": ".parquet",
                                                             "matlab": ".mat"}[fmt]), fmt)
        path = binary.rename(tmp_path / name)
        for argv in (["plot", path], ["plot", path, "v_cart", "-o", tmp_path / "x.png"]):
            code, out, err = _cli(*argv)
            assert code == 1 and "is not a CSV text file: it holds binary data" in err, err
            text = out + err
            assert text.isprintable() or all(c.isprintable() or c == "\n" for c in text), repr(text)
            assert "\x00" not in text


def test_a_foreign_error_message_is_printable():
    assert formats.printable("bad \x00\x1b[2J\u202e end") == "bad \\x00\\x1b[2J\\u202e end"


# ---- 5. railcart error: percent, once, a true verdict -------------------------------------------
def test_the_error_table_is_in_percent_and_ok_only_within_the_tolerance():
    sw = Sweep("full_cycle", 2.0, [
        Point(1e-3, "jacobi", {"M_coupling": 0.179, "v_cart": 0.001, "swing_deg": 0.0001, "rope_length": 0.0},
              "ok"),
        Point(1e-3, "gauss-seidel", {"M_coupling": 0.0066, "v_cart": 0.00066, "swing_deg": 0.00023,
                                     "rope_length": 0.000026}, "ok"),
        Point(2e-2, "gauss-seidel", {k: math.inf for k in TOLERANCE}, "failed", "doStep failed")])
    table = sw.table()
    lines = table.splitlines()
    jac = next(x for x in lines if "jacobi" in x)
    assert "17.9 %" in jac and "0.179" not in jac
    assert jac.endswith("exceeds the tolerance: M_coupling 17.9 % > 3 %")
    gs = next(x for x in lines if "gauss-seidel" in x and x.split()[0] == "1")
    assert "0.66 %" in gs and gs.endswith("  ok")
    failed = next(x for x in lines if x.split()[0] == "20")
    assert failed.rstrip().endswith("failed (doStep failed)") and " ok" not in failed
    assert "tolerance: M_coupling 3 %, v_cart 0.5 %" in lines[0]


def test_railcart_error_prints_each_figure_once(fmu_dir):
    code, out, err = _cli("error", "paper_start_lifting", "--steps", "1", "--stop-time", "0.05",
                          "--fmu-dir", fmu_dir)
    assert code == 0, err
    lines = out.splitlines()
    rows = [x for x in lines if x.split()[:1] == ["1"]]
    assert [r.split()[1] for r in rows] == ["gauss-seidel", "jacobi"], out  # each run once
    figure = rows[0].split()[2]  # M_coupling of gauss-seidel, in percent
    assert rows[0].split()[3] == "%"
    assert sum(figure + " %" in x for x in lines) == 1, out  # in its row only: not printed twice
    progress = [x for x in lines if " h = " in x]
    assert len(progress) == 2 and not any("%" in x for x in progress), out


# ---- 5. a Sobol study of a sample count that is no power of two says so -------------------------
def test_a_sobol_study_whose_samples_are_no_power_of_two_says_so(tmp_path):
    from railcart.study.spec import load as load_study

    text = ('name = "s"\nscenario = "paper_start_lifting"\n[design]\nkind = "sobol"\nsamples = {n}\n'
            '[base.simulation]\nstop_time = 0.01\n'
            '[parameters]\ncart.m2 = {{ distribution = "uniform", min = 5000.0, max = 20000.0 }}\n')
    for n, said in ((12, True), (16, False)):
        path = tmp_path / f"s{n}.toml"
        path.write_text(text.format(n=n))
        st = load_study(path)
        notes = " ".join(st.notes)
        assert ("design.samples = 12 is not a power of two" in notes and "8 or 16" in notes) if said \
            else notes == "", notes


# ---- 5. a summary with --outputs ----------------------------------------------------------------
def test_a_summary_with_outputs_records_what_it_needs(fmu_dir):
    """`--outputs v_cart,M_coupling --summary z.json` wrote "summary": null silently: the columns the
    summary needs are recorded too (and said), the result file holds only the --outputs."""
    code, out, err = _cli("simulate", "paper_start_lifting", "--fmu-dir", fmu_dir, "--stop-time", STOP,
                          "--outputs", "v_cart,M_coupling", "-o", "z.csv", "--summary", "z.json")
    assert code == 0, err
    data = json.loads(Path("z.json").read_text())
    assert data["summary"] is not None and data["summary"]["peak_coupling"] > 0
    assert ("recorded also swing_deg, q[4], M1st, brake_holding, M_brake, E_diss, q[6], dq[6], rope_length "
            "for the summary") in out
    assert result.read("z.csv").names == ("time", "v_cart", "M_coupling")


def test_a_summary_that_cannot_be_made_says_why(tmp_path):
    from railcart.cosim.presentation import jobs
    from railcart.cosim.scenarios.scenario import load

    one = Result(table_from_columns({"time": [0.0], "v_cart": [0.0]}), "x", "gauss-seidel", 1e-3)
    data = json.loads(jobs.write_summary(tmp_path / "z.json", load("paper_start_lifting"), one, None)
                      .read_text())
    assert data["summary"] is None
    assert data["summary_missing"] == "the run recorded no M_coupling, swing_deg, q[4]"


def test_a_plot_with_outputs_has_what_its_panels_need(fmu_dir, monkeypatch):
    """`--plot` with `--outputs v_cart` drew three empty panels: the overview's signals are recorded
    too (and said); the result file holds only the --outputs."""
    from railcart.cosim.presentation import plots

    drawn = {}
    real = plots.overview

    def overview(res, path):
        drawn["names"] = res.names
        return real(res, path)

    monkeypatch.setattr(plots, "overview", overview)
    code, out, err = _cli("simulate", "paper_start_lifting", "--fmu-dir", fmu_dir, "--stop-time", "0.05",
                          "--outputs", "v_cart", "-o", "p.csv", "--plot", "p.png")
    assert code == 0, err
    assert {"M_coupling", "v_cart", "swing_deg", "rope_length"} <= set(drawn["names"])
    assert "recorded also M_coupling, swing_deg, rope_length for the plot" in out
    assert result.read("p.csv").names == ("time", "v_cart")


def test_the_overview_of_the_same_run_is_the_same_image(tmp_path):
    """No wall-clock time in the title: two runs of one scenario give one image."""
    import dataclasses

    from railcart.cosim.presentation import plots

    t = np.linspace(0.0, 1.0, 11)
    cols = {n: np.sin(t + k) for k, n in enumerate(("M_coupling", "v_cart", "swing_deg", "rope_length"))}
    res = Result(table_from_columns({"time": t, **cols}), "same", "gauss-seidel", 0.1, elapsed=1.25)
    a = plots.overview(res, tmp_path / "a.png").read_bytes()
    b = plots.overview(dataclasses.replace(res, elapsed=7.5), tmp_path / "b.png").read_bytes()
    assert a == b


def test_the_speed_of_a_held_cart_is_taken_after_the_stop_only(fmu_dir):
    """`simulate full_cycle --stop-time 14` said `|v| <= 519.6 mm/s over the last swing period` of a
    cart the brake held since 12.5 s: the window reached back before the stop."""
    code, out, err = _cli("simulate", "full_cycle", "--fmu-dir", fmu_dir, "--stop-time", "14",
                          "--outputs", "v_cart", "-o", "f.csv", "--summary", "f.json")
    assert code == 0, err
    s = json.loads(Path("f.json").read_text())["summary"]
    assert s["t_stop"] is not None and 14 - s["t_stop"] < s["swing_period"]
    res = result.read("f.csv")
    held = res.time >= s["t_stop"]
    assert s["v_end"] == pytest.approx(float(np.max(np.abs(res["v_cart"][held]))))
    assert s["v_end"] < 0.01 and s["v_end_window"] == pytest.approx(14 - s["t_stop"])
    line = next(x for x in out.splitlines() if "|v| <=" in x)
    assert "since the stop" in line and "over the last swing period" not in line


def test_the_example_readmes_send_no_one_to_what_is_missing():
    """examples/README.md suggested fmpy's --show-plot (a crash without plotly); the scenarios'
    README sent readers to `fmpy info` for parameters and solver settings it does not list."""
    root = Path(__file__).resolve().parents[1] / "examples"
    text = (root / "README.md").read_text()
    assert "add `--show-plot`" not in text and "`--show-plot` needs plotly" in text
    scenarios = (root / "scenarios" / "README.md").read_text()
    assert "see `fmpy info`" not in scenarios
    start, end = scenarios.index("`W` N, `i1` `i2`"), scenarios.index("and the solver settings of the FMU")
    params = scenarios[start:end]
    assert "docs/interface.md" in params and "`fmpy info` lists\nonly the inputs and outputs" in params


def test_set_takes_a_schedule_entry_as_a_study_file_does(tmp_path):
    """`--set schedule.*` was refused while a study's parameters take schedule.<entry>.<key>."""
    from railcart.cosim.scenarios import settings
    from railcart.cosim.scenarios.scenario import load, loads

    sc = load("full_cycle")
    got = settings.apply(sc, ["schedule.travel stop.travel_brake=1500", "schedule.travel stop.when=q[4] >= 8",
                              "schedule.start.at=0.5"])
    text = sc.path.read_text()
    assert "travel_brake = 3000.0" in text and '"q[4] >= 6.0"' in text
    edited = loads(text.replace("travel_brake = 3000.0", "travel_brake = 1500.0")
                   .replace('"q[4] >= 6.0"', '"q[4] >= 8"'), sc.path)
    start = next(e for e in got.schedule if e.name == "start")
    assert start.at == 0.5
    assert [e for e in got.schedule if e.name != "start"] == [e for e in edited.schedule if e.name != "start"]
    never = tmp_path / "fmus_never_built"
    for item, fragment in (("schedule.nope.at=1", "no schedule entry 'nope' (entries: start, hoist stop, "
                                                  "travel stop)"),
                           ("schedule.start.colour=1", "key one of at, when, travel, hoist"),
                           ("schedule.start.travel_brake=-5", "travel_brake = -5: must be >= 0")):
        code, _, err = _cli("simulate", "full_cycle", "--fmu-dir", never, "--set", item)
        assert code == 1 and f"--set {item}" in err and fragment in err, err
        assert not never.exists()


_NO_SCIPY = (Path(__file__).parent / "native" / "no_scipy.py").read_text()


def test_solver_4_runs_without_scipy_and_a_scipy_solver_says_what_is_missing(fmu_dir, tmp_path):
    """`solver = 4` without scipy ended in "internal error ModuleNotFoundError" and a traceback: RK4
    needs no scipy (its events by bisection); solver 1 without scipy says so in one line."""
    import os
    import subprocess
    import sys

    env = {**os.environ, "RAILCART_CACHE_DIR": str(tmp_path / "cache")}
    code = ("from railcart.cosim.engine import stability\n"
            "from railcart.cosim.scenarios.scenario import load\n"
            "sc = load('paper_start_lifting')\nd = sc.drives()\n"
            "stability.limit(sc.cart_values(), d['travel'].physics(), d['hoist'].physics())")
    subprocess.run([sys.executable, "-c", code], env=env, check=True)  # the stability limit, with scipy

    def run(solver: str, out: str):
        argv = ["simulate", "paper_start_lifting", "--set", f"solver={solver}", "--stop-time", "0.3",
                "-o", str(tmp_path / out), "--fmu-dir", str(fmu_dir)]
        return subprocess.run([sys.executable, "-c", _NO_SCIPY, *argv], env=env, capture_output=True,
                              text=True, timeout=300)

    rk4 = run("4", "rk4.csv")
    assert rk4.returncode == 0, rk4.stderr
    res = result.read(tmp_path / "rk4.csv")
    assert res.t_end == pytest.approx(0.3) and np.max(res["v_cart"]) > 0
    radau = run("1", "radau.csv")
    assert radau.returncode == 1
    err = radau.stderr.strip()
    assert "Traceback" not in err and "internal error" not in err and len(err.splitlines()) == 1, err
    assert "solver = 1: solver radau is scipy's, and scipy is not installed" in err
    assert "pip install scipy" in err


def test_bisect_root_finds_what_brentq_finds():
    from scipy.optimize import brentq

    from railcart.physics.integrate import bisect_root

    cases = ((lambda x: x**3 - 2 * x - 5, 2.0, 3.0), (math.cos, 0.0, 3.0), (lambda x: x - 1e-5, 0.0, 1e-4))
    for f, a, b in cases:
        expected = brentq(f, a, b, xtol=1e-14, rtol=1e-15)
        assert bisect_root(f, a, b, xtol=1e-14, rtol=1e-15) == pytest.approx(expected, abs=2e-14)


def test_a_dymola_result_saved_as_binnormal_is_read(tmp_path):
    """Dymola's "save as" writes the same layout untransposed (binNormal): one row per variable
    name, dataInfo n x 4, data_2 one row per time point."""
    from scipy.io import savemat

    DyMat = pytest.importorskip("DyMat")

    def rows(texts):
        width = max(len(t) for t in texts)
        return np.array([list(t.ljust(width)) for t in texts], dtype="U1")

    t = np.linspace(0.0, 2.0, 5)
    path = tmp_path / "dymola.mat"
    savemat(path, {"Aclass": rows(["Atrajectory", "1.1", "", "binNormal"]),
                   "name": rows(["Time", "cart.J1", "cart.v_cart", "cart.swing_deg"]),
                   "description": rows(["Time in [s]", "inertia [kg.m2]", "velocity [m/s]",
                                        "swing [deg|rad]"]),
                   "dataInfo": np.array([[0, 1, 0, -1], [1, 2, 0, 0], [2, 2, 0, -1], [2, -3, 0, -1]],
                                        dtype=np.int32),
                   "data_1": np.array([[0.0, 56.0], [2.0, 56.0]]),
                   "data_2": np.column_stack([t, 0.1 * t, -t])}, format="4")
    d = DyMat.DyMatFile(str(path))  # the reference reader agrees
    assert np.array_equal(d["cart.v_cart"], 0.1 * t) and np.array_equal(d["cart.swing_deg"], t)
    res = result.read(path)
    assert res.names == ("time", "cart.v_cart", "cart.swing_deg") and np.array_equal(res.time, t)
    assert np.array_equal(res["cart.swing_deg"], t) and res.units["cart.swing_deg"] == "deg"
    assert res.parameters == {"cart.J1": (56.0, "kg.m2", "inertia")}


def test_railcart_sweep_prints_the_note_of_a_sobol_design(tmp_path):
    """Every run of this study is invalid (a negative damping): no FMU, no Dask, only the design."""
    path = tmp_path / "s.toml"
    path.write_text('name = "nothing_runs_sobol"\nscenario = "full_cycle"\n'
                    '[design]\nkind = "sobol"\nsamples = 3\n'
                    '[parameters]\ncart.b2 = { distribution = "normal", mean = -1000.0, std = 1.0 }\n')
    code, out, err = _cli("sweep", path, "-o", tmp_path / "out")
    assert code == 0, err
    lines = out.splitlines()
    assert lines[0].startswith("study nothing_runs_sobol: 9 runs (Sobol/Saltelli, 3 samples")
    assert lines[1] == ("  note: design.samples = 3 is not a power of two: a Sobol sequence is balanced only "
                        "at 2^k points, so the sensitivity indices converge slower (SALib warns of it); 2 or "
                        "4 samples would keep its balance properties")
