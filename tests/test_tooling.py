"""What users reach for around a run (issue 12): --set and Scenario.replace checked as a file is,
result files in CSV, MAT and Parquet read back equal to the run, the JSON summary, `railcart plot`
and `railcart animate` images of the expected size and content, progress before the run, the
README's "From Python" block."""

from __future__ import annotations

import contextlib
import io
import json
import math
import re
from pathlib import Path

import numpy as np
import pytest
from matplotlib.image import imread

from railcart.cli import main
from railcart.cosim.presentation import animation, jobs, plotting
from railcart.cosim.results import formats, result
from railcart.cosim.results.result import Result, RunError, table_from_columns
from railcart.cosim.scenarios import settings
from railcart.cosim.scenarios.scenario import (
    Action,
    Entry,
    ScenarioError,
    checked,
    load,
    loads,
    parse,
    to_data,
)
from railcart.physics.parameters import DEFAULTS as D
from railcart.physics.parameters import travel_resistance

ROOT = Path(__file__).resolve().parents[1]
SHIPPED = sorted(p.stem for p in (ROOT / "examples" / "scenarios").glob("*.toml"))
RUN_STOP = 1.0  # s: the start transient (peak coupling torque at 0.05 s) and a part of the first swing


@pytest.fixture(autouse=True)
def _in_tmp(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)


def _cli(*argv: str) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(list(argv))
    return code, out.getvalue(), err.getvalue()


# ---- --set and Scenario.replace -----------------------------------------------------------------
@pytest.mark.parametrize("name", SHIPPED)
def test_a_scenario_is_its_file_data(name):
    sc = load(name)
    assert parse(to_data(sc), sc.path) == sc
    assert checked(sc) == sc


def test_set_items_equal_the_edited_file(tmp_path):
    """--set gives the scenario that editing the file gives (names as the files use them)."""
    sc = load("full_cycle")
    items = ["m2=5000", "cart.L=9", "travel.lambda_k=2.2", "hoist.n_n=1400", "q[6]=0.05", "dq[4]=0.1",
             "simulation.tolerance=1e-8", "small_angle=true", "solver=0"]
    got = settings.apply(sc, items)
    text = (ROOT / "examples" / "scenarios" / "full_cycle.toml").read_text()
    assert "L = 6.0\n" in text and "lambda_k" not in text and "[initial]" not in text
    edited = loads(text.replace("L = 6.0\n", "L = 9.0\nm2 = 5000.0\nsmall_angle = true\nsolver = 0\n"
                                "[initial]\n\"q[6]\" = 0.05\n\"dq[4]\" = 0.1\n")
                   .replace('preset = "travel_kloss"', 'preset = "travel_kloss"\nlambda_k = 2.2')
                   .replace('preset = "hoist_kloss"', 'preset = "hoist_kloss"\nn_n = 1400.0')
                   .replace("[simulation]", "[simulation]\ntolerance = 1e-8"), str(sc.path))
    assert got == edited
    assert got.cart == {"L": 9.0, "m2": 5000.0, "small_angle": True, "solver": 0}
    assert got.travel.values["lambda_k"] == 2.2 and got.hoist.values["n_n"] == 1400.0
    assert got.initial == {"q[6]": 0.05, "dq[4]": 0.1} and got.tolerance == 1e-8
    # a preset or a constant torque replaces the drive; other items of that drive go on top
    other = settings.apply(sc, ["travel.M_start=30", "travel.preset=travel_linear"])
    assert other.travel.preset == "travel_linear" and other.travel.values["M_start"] == 30.0
    assert settings.apply(sc, ["hoist.torque=900"]).hoist.torque == 900.0


SET_REFUSED = [
    ("m2=-1", "--set m2=-1: cart.m2 = -1.0: parameter m2 = -1.0 kg is outside its range [1, 1e+06] kg"),
    ("cart.L=99", "--set cart.L=99: cart.L = 99"),
    ("m2=heavy", "--set m2=heavy: cart.m2 = 'heavy': must be a number"),
    ("m2=nan", "--set m2=nan: cart.m2 = nan: must be finite"),
    ("q[6]=2", '--set q[6]=2: initial."q[6]" = 2.0: start value q[6] = 2.0 rad is outside its range'),
    ("travel.n_0=1e300", "--set travel.n_0=1e300: motors.travel.n_0 = 1e+300: parameter n_0 = 1e+300 rpm is "
                         "outside its range [1, 100000] rpm"),
    ("travel.preset=nope", "--set travel.preset=nope: motors.travel.preset = 'nope': unknown preset"),
    ("solver=9", "--set solver=9: cart.solver = 9: parameter solver = 9 must be one of 0 (compiled)"),
    ("small_angle=2", "--set small_angle=2: cart.small_angle = 2: must be true or false"),
    ("simulation.stop_time=0", "--set simulation.stop_time=0: simulation.stop_time = 0: must be > 0"),
    ("cart.m22=5", "--set cart.m22=5: unknown name 'cart.m22'; did you mean cart.m2"),
    ("travel.Mk_ratio=2.2", "--set travel.Mk_ratio=2.2: unknown name 'travel.Mk_ratio'; did you mean"),
    ("lambda_k=2", "--set lambda_k=2: 'lambda_k' is a motor parameter: give the drive, travel.lambda_k or "
                   "hoist.lambda_k"),
    ("q[7]=1", "--set q[7]=1: unknown name 'q[7]'"),
    ("m2", "--set 'm2': give NAME=VALUE"),
]


@pytest.mark.parametrize("item,message", SET_REFUSED, ids=[i for i, _ in SET_REFUSED])
def test_a_bad_set_item_is_refused_before_anything_runs(tmp_path, item, message):
    code, out, err = _cli("simulate", "paper_start_lifting", "--set", item,
                          "--fmu-dir", str(tmp_path / "fmus"), "-o", "x.csv")
    assert code == 1 and err.startswith(f"railcart simulate: error: {message}"), err
    assert "Traceback" not in err and out == ""
    assert not (tmp_path / "fmus").exists() and not Path("x.csv").exists()


def test_run_options_are_checked_as_the_file_keys(tmp_path):
    fmus = str(tmp_path / "fmus")
    code, _, err = _cli("simulate", "paper_start_lifting", "--step", "0.001", "--output-interval", "0.0015",
                        "--fmu-dir", fmus)
    assert code == 1 and ("--output-interval 0.0015: simulation.output_interval = 0.0015: must be a "
                          "multiple of the step 0.001 s") in err
    code, _, err = _cli("simulate", "paper_start_lifting", "--output-interval", "0.0015", "--fmu-dir", fmus)
    assert code == 1 and "must be a multiple of the step 0.001 s" in err  # the master's default step
    code, _, err = _cli("simulate", "paper_start_lifting", "--outputs", "v_cart,q[9]", "--fmu-dir", fmus)
    assert code == 1 and "--outputs q[9]: no such signal in this scenario; did you mean q[6]" in err
    code, _, err = _cli("simulate", "full_cycle", "--set", "hoist.torque=900", "--outputs", "hoist.slip",
                        "--fmu-dir", fmus)
    assert code == 1 and "--outputs hoist.slip: no such signal" in err  # a torque source has only M
    assert not (tmp_path / "fmus").exists()


def test_scenario_replace_refuses_what_a_file_may_not_say():
    sc = load("paper_start_lifting")
    with pytest.raises(ScenarioError, match=r"cart\.m2 = -1\.0: parameter m2 = -1\.0 kg is outside its range "
                                            r"\[1, 1e\+06\] kg"):
        sc.replace(cart={**sc.cart, "m2": -1})
    for change, fragment in (({"initial": {"q[6]": 2.0}}, 'initial."q[6]" = 2.0'),
                             ({"cart": {"solver": 9}}, "cart.solver = 9"),
                             ({"cart": {"m3": 1.0}}, "cart.m3 = 1.0: unknown key"),
                             ({"stop_time": float("inf")}, "simulation.stop_time = inf: must be finite"),
                             ({"outputs": ("v_kart",)}, "simulation.outputs[0] = 'v_kart': unknown output"),
                             ({"schedule": (Entry("x", sc.schedule[0].action, at=-1.0),)},
                              "schedule[0] ('x').at = -1.0: must be >= 0")):
        with pytest.raises(ScenarioError) as info:
            sc.replace(**change)
        assert f"paper_start_lifting.toml: {fragment}" in str(info.value), (change, str(info.value))
    good = sc.replace(cart={**sc.cart, "m2": 5000})
    assert good.cart["m2"] == 5000.0 and good.path == sc.path


# ---- a run, its files ----------------------------------------------------------------------------
@pytest.fixture(scope="module")
def run(fmu_dir, tmp_path_factory):
    """paper_start_lifting for RUN_STOP s with --set, as CSV with a summary; (job, folder, log)."""
    out = tmp_path_factory.mktemp("run")
    lines: list[str] = []
    job = jobs.simulate("paper_start_lifting", stop_time=RUN_STOP, output=out / "run.csv", fmu_dir=fmu_dir,
                        settings=["m2=5000", "cart.L=5.5", "q[6]=0.02"], summary=out / "run.json",
                        log=lines.append)
    return job, out, lines


def test_set_values_reach_the_fmus(run):
    job, _, _ = run
    res = job.results["paper_start_lifting"]
    assert res.ok, res.message
    assert res.t_end == pytest.approx(RUN_STOP)
    assert res["q[6]"][0] == 0.02 and res["rope_length"][0] == pytest.approx(5.5, abs=1e-12)
    # at the start (driveline unstrained, payload at rest): U = -m2 g l cos q6 (Eq. 5) with the set m2
    m2, g, l, q6 = 5000.0, D["g"], 5.5, 0.02
    assert res["E_pot"][0] == pytest.approx(-m2 * g * l * math.cos(q6), rel=1e-9)
    assert res["y_payload"][0] == pytest.approx(-l * math.cos(q6), rel=1e-12)


def test_csv_has_plain_names_lf_endings_and_reads_back_equal(run, tmp_path):
    import pandas as pd

    job, out, _ = run
    res = job.results["paper_start_lifting"]
    raw = (out / "run.csv").read_bytes()
    assert b"\r" not in raw and raw.endswith(b"\n")
    header = raw.split(b"\n", 1)[0].decode()
    assert header.startswith('"time","q[1]"') and '"q[4]"' in header  # as fmpy writes them (issue 18)
    assert '"M_coupling"' in header and '"travel.direction"' in header
    df = pd.read_csv(out / "run.csv")
    assert list(df.columns) == list(res.names)
    for title in df.columns:
        assert np.array_equal(df[title].to_numpy(), res[title]), title  # the same doubles
    back = result.read(out / "run.csv")  # the units by name: the cart's and the motors' interfaces
    assert back.names == res.names and back.units["v_cart"] == "m/s" and back.units["travel.M"] == "N.m"
    united = res.write(tmp_path / "units.csv", csv_units=True)  # --csv-units: name [unit]
    header = united.read_text().split("\n", 1)[0]
    assert header.startswith('"time [s]","q[1] [rad]"') and '"q[4] [m]"' in header
    assert '"M_coupling [N.m]"' in header and '"travel.direction"' in header  # no unit: the name alone
    for title in pd.read_csv(united).columns:
        name, unit = formats.split_header(title)
        assert unit == res.units[name]
    back = result.read(united)
    assert back.names == res.names and back.units == res.units


@pytest.mark.parametrize("suffix", [".mat", ".parquet"])
def test_matlab_and_parquet_read_back_equal(run, suffix, tmp_path):
    """The column-vector MAT (--format matlab) and Parquet; the Modelica MAT: tests/test_results.py."""
    job, _, _ = run
    res = job.results["paper_start_lifting"]
    path = res.write(tmp_path / f"run{suffix}", "matlab" if suffix == ".mat" else None)
    if suffix == ".mat":
        from scipy.io import loadmat

        assert path.read_bytes()[:10] == b"MATLAB 5.0"
        m = loadmat(path)
        names = [str(x[0][0]) for x in m["names"]]
        assert names == list(res.names)
        for k, name in enumerate(names):
            var = str(m["variables"][k][0][0])
            assert re.fullmatch(r"[A-Za-z]\w*", var), var  # a MATLAB variable name
            assert m[var].shape == (len(res), 1) and np.array_equal(m[var][:, 0], res[name]), name
        assert m["q_4"] is not None and m["travel_M"] is not None
        units = [str(x[0][0]) if x[0].size else "" for x in m["units"]]
        assert units == [res.units[n] for n in names]
        assert json.loads(str(m["info"][0]))["scenario"] == "paper_start_lifting"
    else:
        import pandas as pd
        import pyarrow.parquet as pq

        df = pd.read_parquet(path)
        assert list(df.columns) == list(res.names)
        for name in res.names:
            assert np.array_equal(df[name].to_numpy(), res[name]), name
        schema = pq.read_schema(path)
        assert schema.field("v_cart").metadata == {b"unit": b"m/s"}
        assert json.loads(schema.metadata[b"railcart"])["status"] == "ok"
    back = result.read(path)
    assert back.names == res.names and back.units == {**res.units}
    assert all(np.array_equal(back[n], res[n]) for n in res.names)


def test_to_pandas(run):
    job, _, _ = run
    res = job.results["paper_start_lifting"]
    df = res.to_pandas()
    assert df.index.name == "time" and np.array_equal(df.index.to_numpy(), res.time)
    assert list(df.columns) == list(res.names[1:]) and np.array_equal(df["v_cart"].to_numpy(), res["v_cart"])
    assert df.attrs["units"]["M_coupling"] == "N.m"
    assert list(res.to_pandas(time_index=False).columns) == list(res.names)


def test_the_summary_json_is_the_run(run):
    job, out, lines = run
    res = job.results["paper_start_lifting"]
    data = json.loads((out / "run.json").read_text())
    assert data["scenario"] == "paper_start_lifting" and data["ok"] is True and data["status"] == "ok"
    assert data["settings"] == ["m2=5000", "cart.L=5.5", "q[6]=0.02"]
    assert data["rows"] == len(res) and data["columns"] == list(res.names) and data["t_end"] == RUN_STOP
    s = data["summary"]
    assert s["peak_coupling"] == pytest.approx(float(np.max(res["M_coupling"])))
    assert s["v_max"] == pytest.approx(float(np.max(res["v_cart"])))
    assert s["swing_period"] is None  # too few swings in 1 s: null, not NaN
    W = travel_resistance({"m2": 5000.0})  # the resistance follows the lighter payload (W_specific)
    assert W < D["W"] and s["ratio"] == pytest.approx(s["peak_coupling"] / (W * D["r"]))
    assert str(out / "run.csv") in data["files"] and [e["name"] for e in data["events"]][0] == "start"
    printed = next(x for x in lines if "peak coupling torque" in x)
    assert f"{s['peak_coupling']:.0f} N.m" in printed


def test_the_format_follows_the_extension(fmu_dir, tmp_path):
    fmus = str(fmu_dir)
    code, _, err = _cli("simulate", "paper_start_lifting", "--fmu-dir", fmus, "-o", "x.txt")
    assert code == 1 and "x.txt: unknown result file extension '.txt'" in err and not Path("x.txt").exists()
    code, out, err = _cli("simulate", "paper_start_lifting", "--fmu-dir", fmus, "--stop-time", "0.1",
                          "-o", "x.mat", "--outputs", "q[*],v_cart,travel.*", "--output-interval", "0.01")
    assert code == 0, err
    assert Path("x.mat").read_bytes()[20:27] == b"Aclass\x00"  # MAT v4, Modelica layout: not a CSV
    res = result.read("x.mat")
    assert res.names == ("time", *[f"q[{i}]" for i in range(1, 7)], "v_cart", "travel.w", "travel.direction",
                         "travel.M", "travel.M_motor", "travel.n_motor", "travel.slip", "travel.P")
    assert np.allclose(res.time, np.arange(11) * 0.01, rtol=0, atol=1e-12)
    code, _, err = _cli("simulate", "paper_start_lifting", "--fmu-dir", fmus, "--stop-time", "0.02",
                        "--format", "parquet")
    assert code == 0, err
    assert Path("out/paper_start_lifting.parquet").read_bytes()[:4] == b"PAR1"


def test_the_run_is_announced_and_warned_of_before_it_runs(fmu_dir):
    lines: list[str] = []
    jobs.simulate("full_cycle", step=0.01, stop_time=0.05, output="w.csv", fmu_dir=fmu_dir, log=lines.append)
    text = "\n".join(lines)
    start = next(k for k, x in enumerate(lines)
                 if x.startswith("  running 0.05 s at a step of 10 ms (5 steps"))
    warn = next(k for k, x in enumerate(lines) if x.startswith("  warning: step 10 ms is above the stability "
                                                                "limit"))
    done = next(k for k, x in enumerate(lines) if "rows to t = 0.05 s" in x)
    writing = next(k for k, x in enumerate(lines) if x.startswith("  writing w.csv (6 rows x 55 columns)"))
    wrote = next(k for k, x in enumerate(lines) if x.startswith("  wrote w.csv ("))
    assert start < warn < done < writing < wrote, text
    assert "note: step 10 ms" not in text  # said once, before the run


def test_check_raises_on_a_failed_run_after_writing(fmu_dir):
    """Lowering from 11.9 m: the rope reaches l_max = 12 m at about 0.84 s (fmi2Discard)."""
    sc = load("paper_start_lifting")
    sc = settings.apply(sc, ["cart.L=11.9"]).replace(
        schedule=(Entry("start", Action(travel=1, hoist=-1), at=0.0),))
    with pytest.raises(RunError) as info:
        jobs.simulate(sc, stop_time=2.0, output="fail.parquet", fmu_dir=fmu_dir, summary="fail.json",
                      check=True, log=lambda *a: None)
    res = info.value.result
    assert res.status == "failed" and 0.5 < res.t_end < 1.0
    back = result.read("fail.parquet")
    assert len(back) == len(res) and back.status == "failed"
    assert json.loads(Path("fail.json").read_text())["ok"] is False
    job = jobs.simulate(sc, stop_time=2.0, output="fail.csv", fmu_dir=fmu_dir, log=lambda *a: None)
    assert not job.ok  # without check: the job says so, nothing raised


# ---- railcart plot ------------------------------------------------------------------------------
def _png(path: Path) -> np.ndarray:
    img = imread(path)
    assert img[..., :3].std() > 0.05  # not a blank canvas
    return img


def test_plot_writes_one_axis_per_unit(run, tmp_path):
    job, out, _ = run
    res = job.results["paper_start_lifting"]
    fig = plotting.signals_figure(res, ["v_cart", "M_coupling", "swing_deg", "M1", "dq[4]"])
    assert [ax.get_ylabel() for ax in fig.axes] == ["m/s", "N·m", "deg"]
    assert [[t.get_text() for t in ax.get_legend().get_texts()] for ax in fig.axes] == \
        [["v_cart", "dq[4]"], ["M_coupling", "M1"], ["swing_deg"]]
    assert fig.axes[-1].get_xlabel() == "time (s)" and fig.axes[-1].get_xlim() == (0.0, RUN_STOP)
    for ax in fig.axes:  # each line is its signal against time
        for line in ax.get_lines():
            assert np.array_equal(line.get_xdata(), res.time)
            assert np.array_equal(line.get_ydata(), res[line.get_label()])
    code, text, err = _cli("plot", str(out / "run.csv"), "v_cart", "M_coupling", "swing_deg", "M1", "dq[4]",
                           "-o", str(tmp_path / "p.png"))
    assert code == 0, err
    assert _png(tmp_path / "p.png").shape[:2] == (800, 1200)
    code, _, err = _cli("plot", str(out / "run.csv"), "q[*]", "--size", "640x480")
    assert code == 0, err
    assert _png(out / "run_plot.png").shape[:2] == (480, 640)
    code, text, _ = _cli("plot", str(out / "run.csv"))
    assert code == 0 and "  q[4] [m]\n" in text and "  travel.direction\n" in text
    code, _, err = _cli("plot", str(out / "run.csv"), "v_kart")
    assert code == 1 and "signal v_kart: no such signal in" in err and "did you mean v_cart" in err
    code, _, err = _cli("plot", str(tmp_path / "none.csv"), "v_cart")
    assert code == 1 and "no such result file" in err


@pytest.mark.slow  # renders images
def test_plot_reads_fmpys_csv(tmp_path):
    """fmpy's own writer (quoted names, no units, True/False): the cart's units are known."""
    from fmpy.util import write_csv

    t = np.linspace(0.0, 1.0, 101)
    arr = np.zeros(101, dtype=[("time", "f8"), ("v_cart", "f8"), ("brake_holding", "?"), ("q[4]", "f8")])
    arr["time"], arr["v_cart"], arr["q[4]"] = t, np.sin(t), t**2
    arr["brake_holding"] = t > 0.5
    write_csv(str(tmp_path / "f.csv"), arr)
    assert "True" in (tmp_path / "f.csv").read_text()
    res = result.read(tmp_path / "f.csv")
    assert res.units == {"time": "s", "v_cart": "m/s", "brake_holding": "1", "q[4]": "m"}
    assert np.array_equal(res["brake_holding"], (t > 0.5).astype(float))
    assert np.array_equal(res["v_cart"], np.sin(t))
    code, _, err = _cli("plot", str(tmp_path / "f.csv"), "v_cart", "q[4]", "brake_holding")
    assert code == 0, err
    assert _png(tmp_path / "f_plot.png").shape[:2] == (800, 1200)


# ---- railcart animate ---------------------------------------------------------------------------
CART_RGB = np.array([0x4A, 0x7A, 0xB5])
PAYLOAD_RGB = np.array([0xC8, 0x87, 0x3A])


def _blob(frame: np.ndarray, rgb: np.ndarray) -> tuple[float, float, float, float]:
    """Centre (row, column) and extent (height, width) in px of the largest patch of this colour
    (its black edge and anything drawn over it excluded)."""
    from scipy import ndimage

    mask = np.abs(frame[..., :3].astype(int) - rgb).max(axis=-1) <= 12
    labels, n = ndimage.label(mask)
    assert n, "colour not found"
    rows, cols = np.nonzero(labels == 1 + int(np.argmax(np.bincount(labels.ravel())[1:])))
    assert rows.size > 50, "colour not found"
    return rows.mean(), cols.mean(), rows.max() - rows.min() + 1, cols.max() - cols.min() + 1


@pytest.mark.slow  # renders a film
def test_animate_draws_the_payload_to_scale(run, tmp_path):
    """The film's frames: the payload block where the FMU says the payload is (x_payload, y_payload
    below the suspension point), at one scale for both directions, and the GIF shows it there."""
    from PIL import Image

    job, out, _ = run
    res = job.results["paper_start_lifting"]
    code, text, err = _cli("animate", str(out / "run.csv"), "-o", str(tmp_path / "a.gif"), "--fps", "5",
                           "--size", "480x360")
    assert code == 0, err
    im = Image.open(tmp_path / "a.gif")
    assert im.size == (480, 360) and im.n_frames == int(RUN_STOP * 5) + 1 and im.info["duration"] == 200
    film = animation.scene(result.read(out / "run.csv"), fps=5, size=(480, 360))
    ax, r = film.fig.axes[0], film.wheel_radius
    (x0, y0), (x1, y1) = ax.transData.transform([(0.0, 0.0), (1.0, 1.0)])
    assert x1 - x0 == pytest.approx(y1 - y0, rel=1e-9)  # px per m, the same along and across the rail
    for k in (0, 2, im.n_frames - 1):
        film.draw(k)
        i = int(np.searchsorted(res.time, film.times[k] + 1e-12, side="right") - 1)
        p = np.array([res["x_payload"][i], r + res["y_payload"][i]])
        block = film.parts["block"].get_xy()[:4]
        assert np.allclose(block.mean(axis=0), p, atol=1e-9)  # the block is centred on the payload
        assert np.hypot(*(block[0] - block[1])) == pytest.approx(animation.PAYLOAD_SIDE)
        rope = np.column_stack(film.parts["rope"].get_data())
        assert np.allclose(rope[0], (res["q[4]"][i], r))  # hung from the cart
        assert np.hypot(*(rope[1] - rope[0])) + animation.PAYLOAD_SIDE / 2 == \
            pytest.approx(res["rope_length"][i], rel=1e-9)
        assert film.parts["body"].get_x() + animation.CART_LENGTH / 2 == pytest.approx(res["q[4]"][i])
        assert f"t = {film.times[k]:7.3f} s" in film.parts["state"].get_text()
        assert f"M_coupling = {res['M_coupling'][i]:7.0f} N·m" in film.parts["state"].get_text()
        # in the GIF: the payload's colour patch where the payload is
        im.seek(k)
        frame = np.asarray(im.convert("RGB"))
        row, col, height, width = _blob(frame, PAYLOAD_RGB)
        px, py = ax.transData.transform(p)
        assert abs(col - px) < 2 and abs(row - (im.size[1] - py)) < 2, (k, row, col, px, py)
        assert height == pytest.approx(animation.PAYLOAD_SIDE * (x1 - x0), abs=3)
        crow, ccol, _, _ = _blob(frame, CART_RGB)
        assert crow < row and abs(ccol - ax.transData.transform((res["q[4]"][i], 0))[0]) < 2


@pytest.mark.slow  # renders images
def test_animate_writes_mp4_where_ffmpeg_is_found(run, tmp_path, monkeypatch):
    job, out, _ = run
    if animation.ffmpeg() is None:
        pytest.fail("no ffmpeg: pip install imageio-ffmpeg (in the test extras) or apt-get install ffmpeg")
    import imageio_ffmpeg

    code, _, err = _cli("animate", str(out / "run.csv"), "-o", str(tmp_path / "a.mp4"), "--fps", "5",
                        "--size", "320x240", "--end", "0.6")
    assert code == 0, err
    frames = imageio_ffmpeg.read_frames(str(tmp_path / "a.mp4"))
    meta = next(frames)
    assert tuple(meta["size"]) == (320, 240) and sum(1 for _ in frames) == 4
    monkeypatch.setattr(animation, "ffmpeg", lambda: None)
    code, _, err = _cli("animate", str(out / "run.csv"), "-o", str(tmp_path / "b.mp4"))
    assert code == 1 and "MP4 needs ffmpeg, and none was found" in err and not (tmp_path / "b.mp4").exists()


def test_animate_refuses_what_it_cannot_draw(tmp_path):
    res = Result(table_from_columns({"time": np.linspace(0, 1, 11), "v_cart": np.zeros(11)}), "bare",
                 "gauss-seidel", 0.1)
    res.write(tmp_path / "bare.csv")
    code, _, err = _cli("animate", str(tmp_path / "bare.csv"))
    assert code == 1 and "the result has no q[4], x_payload and y_payload" in err and "--outputs" in err
    code, _, err = _cli("animate", str(tmp_path / "bare.csv"), "-o", str(tmp_path / "x.webm"))
    assert code == 1 and "unknown animation extension '.webm'; use .gif or .mp4" in err
    with pytest.raises(ValueError, match="is more than"):
        animation.frame_times(np.array([0.0, 1e4]), 20.0, 1.0, None, None)


# ---- the README's notebook path -----------------------------------------------------------------
def test_the_readme_from_python_block_runs(fmu_dir, monkeypatch):
    import matplotlib

    matplotlib.use("Agg")
    from railcart.cosim.engine import fmus

    monkeypatch.setattr(fmus, "default_dir", lambda: fmu_dir)  # run(sc) without fmu_dir: the test's FMUs
    text = (ROOT / "README.md").read_text()
    block = re.search(r"## From Python\n.*?```python\n(.*?)```", text, re.S)[1]
    scope: dict = {}
    exec(compile(block, "README.md (From Python)", "exec"), scope)
    res, df = scope["res"], scope["df"]
    assert res.ok and res.t_end == pytest.approx(10.0) and res["q[6]"][0] == 0.05
    assert scope["sc"].cart["m2"] == 5000.0 and df.attrs["units"]["v_cart"] == "m/s"
    assert np.array_equal(result.read("out/heavy.parquet")["v_cart"], res["v_cart"])
