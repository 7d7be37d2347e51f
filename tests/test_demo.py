"""The main job end to end as a user runs it: `railcart demo`, `railcart verify`, and
`fmpy simulate` on the recorded input file of examples/inputs."""

from __future__ import annotations

import contextlib
import csv
import io
import math
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from matplotlib.image import imread

from railcart.cli import main
from railcart.cosim.results.result import read_csv
from railcart.physics.parameters import DEFAULTS as D

pytestmark = pytest.mark.slow  # end to end: whole runs in other processes and hosts

ROOT = Path(__file__).resolve().parents[1]
INPUTS = ROOT / "examples" / "inputs" / "paper_start_lifting.csv"
DEMO_STOP = 2.0  # s: the start transient with the peak coupling torque (0.05 s) and the first swing


def _png_ok(path: Path) -> None:
    assert path.is_file(), path
    img = imread(path)
    assert img.shape[0] > 300 and img.shape[1] > 600, img.shape
    assert img[..., :3].std() > 0.05  # not a blank canvas


@pytest.fixture(scope="module")
def demo(fmu_dir, tmp_path_factory):
    out = tmp_path_factory.mktemp("demo")
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        code = main(["demo", "-o", str(out), "--fmu-dir", str(fmu_dir), "--stop-time", str(DEMO_STOP)])
    return code, out, buf.getvalue()


def test_demo_writes_csv_and_the_papers_figures(demo):
    code, out, text = demo
    assert code == 0, text
    for name in ("paper_start_lifting.csv", "full_cycle.csv", "paper_start_lifting_inputs.csv"):
        assert (out / name).is_file(), name
    for name in ("fig4_coupling_torque.png", "fig5_cart_velocity.png", "fig6_swing_angle.png",
                 "full_cycle.png"):
        _png_ok(out / name)
    res = read_csv(out / "paper_start_lifting.csv")
    assert res["time"][-1] == pytest.approx(DEMO_STOP) and len(res["time"]) == 2001
    for name in ("M_coupling", "v_cart", "swing_deg", "rope_length", "M1", "M2", "travel.M"):
        assert name in res and np.all(np.isfinite(res[name])), name
    for f in ("paper_start_lifting.csv", "fig4_coupling_torque.png", "full_cycle.png"):
        assert str(out / f) in text  # the files are listed


def test_demo_summary(demo):
    code, out, text = demo
    assert "Summary" in text
    m = re.search(r"peak coupling torque (\d+) N\.m at t = ([\d.]+) s = ([\d.]+) x the static value "
                  r"W r = (\d+) N\.m", text)
    assert m, text
    peak, t_peak, ratio, static = float(m[1]), float(m[2]), float(m[3]), float(m[4])
    # the paper: "about 2.5 times" the static value, in the start transient
    assert 2.0 <= ratio <= 3.0 and t_peak < 0.5
    assert static == pytest.approx(D["W"] * D["r"], abs=0.5)
    # the printed figures are those of the CSV
    res = read_csv(out / "paper_start_lifting.csv")
    assert peak == pytest.approx(res["M_coupling"].max(), abs=0.5)
    v = re.search(r"maximum cart speed ([\d.]+) m/s", text)
    assert float(v[1]) == pytest.approx(res["v_cart"].max(), abs=1e-3)
    assert re.search(r"swing: amplitude ([\d.]+) deg", text)
    assert "full_cycle:" in text


def test_verify_writes_figs_8_9_and_agreement(fmu_dir, tmp_path, capsys):
    T = 6.0
    assert main(["verify", "-o", str(tmp_path), "--fmu-dir", str(fmu_dir), "--stop-time", str(T)]) == 0
    text = capsys.readouterr().out
    _png_ok(tmp_path / "fig8_verification_velocity.png")
    _png_ok(tmp_path / "fig9_verification_swing.png")
    # Eq. 13 from rest with a constant driving force, computed here
    F, W, m1, m2, L, g = 5000.0, D["W"], D["m1"], D["m2"], D["L"], D["g"]
    w = math.sqrt((m1 + m2) * g / (m1 * L))
    a = (F - W) / (m1 + m2)
    neg = read_csv(tmp_path / "verify_negligible_inertias.csv")
    t = neg["time"]
    v = a * (t + m2 / (m1 * w) * np.sin(w * t))
    phi = -a / g * (1 - np.cos(w * t))
    assert t[-1] == pytest.approx(T)
    assert np.max(np.abs(neg["v_cart"] - v)) < 0.01 * v.max()
    assert np.max(np.abs(np.radians(neg["swing_deg"]) - phi)) < 0.01 * np.abs(phi).max()
    # the agreement printed: within 1 %, the period that of Eq. 13
    lines = {k: next(x for x in text.splitlines() if k in x)
             for k in ("negligible inertias", "real inertias")}
    pat = r"velocity differs from Eq\. 13 by at most ([\d.]+)% of its peak, swing angle by ([\d.]+)%; " \
          r"period ([\d.]+) s"
    vn, pn, Tn = (float(x) for x in re.search(pat, lines["negligible inertias"]).groups())
    assert vn < 1 and pn < 1 and Tn == pytest.approx(2 * math.pi / w, rel=0.005)
    # real inertias: the rotors add (J1 + J2 + J3)/r^2 to the cart mass; longer period, slower start
    vr, pr, Tr = (float(x) for x in re.search(pat, lines["real inertias"]).groups())
    m1r = m1 + (D["J1"] + D["J2"] + D["J3"]) / D["r"] ** 2
    assert Tr == pytest.approx(2 * math.pi * math.sqrt(m1r * L / ((m1r + m2) * g)), rel=0.01)
    assert Tr > 1.03 * Tn and vr > 5 * vn
    real = read_csv(tmp_path / "verify_real_inertias.csv")
    assert real["q[4]"][-1] < neg["q[4]"][-1]


def _fmpy() -> list[str]:
    script = Path(sys.executable).parent / "fmpy"
    return [str(script)] if script.is_file() else [sys.executable, "-m", "fmpy.cli"]


def _read_fmpy_csv(path: Path) -> dict[str, np.ndarray]:
    with path.open() as f:
        rows = list(csv.reader(f))
    conv = {"True": 1.0, "False": 0.0}
    return {name: np.array([conv[r[k]] if r[k] in conv else float(r[k]) for r in rows[1:]])
            for k, name in enumerate(rows[0])}


def test_recorded_input_file_is_what_the_demo_writes(demo):
    """examples/inputs/paper_start_lifting.csv is the demo's paper_start_lifting_inputs.csv
    (of a full 20 s run; the demo here ran DEMO_STOP s of it)."""
    _, out, _ = demo
    committed, fresh = read_csv(INPUTS), read_csv(out / "paper_start_lifting_inputs.csv")
    assert list(committed) == ["time", "M1", "M2", "M1st", "M2st"]
    assert committed["time"][-1] == pytest.approx(20.0) and np.allclose(np.diff(committed["time"]), 0.01)
    n = len(fresh["time"]) - 1  # the last row of the short run is its end point, not a 10 ms mean
    for name in committed:
        assert np.allclose(committed[name][:n], fresh[name][:n], rtol=1e-6, atol=1e-6), name


def test_fmpy_simulate_on_recorded_inputs_reproduces_the_master(demo, railcart_fmu, tmp_path):
    """The README's shell command (for the first DEMO_STOP s) against the master's outputs."""
    _, out, _ = demo
    result = tmp_path / "fmpy_out.csv"
    cmd = [*_fmpy(), "simulate", str(railcart_fmu), "--input-file", str(INPUTS), "--output-interval", "0.01",
           "--stop-time", str(DEMO_STOP), "--output-file", str(result)]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    f = _read_fmpy_csv(result)
    master = read_csv(out / "paper_start_lifting.csv")
    assert f["time"][-1] == pytest.approx(DEMO_STOP)
    idx = np.searchsorted(master["time"], f["time"] - 1e-9)
    assert np.allclose(master["time"][idx], f["time"], atol=1e-9)
    tol = {"q[4]": 0.002, "v_cart": 0.005, "swing_deg": 0.005, "rope_length": 0.002, "M_coupling": 0.05}
    for name, rel in tol.items():
        ref = master[name][idx]
        err = np.max(np.abs(f[name] - ref)) / np.ptp(ref)
        assert err < rel, (name, err)
    # the inputs reached the FMU: the cart moved and the payload was lifted
    assert f["v_cart"][-1] > 0.05 and f["rope_length"][-1] < 6.0 - 0.05
    # the README's next step: railcart plot and animate on fmpy's file (units from the cart's interface)
    png = tmp_path / "fmpy_plot.png"
    assert main(["plot", str(result), "v_cart", "swing_deg", "M_coupling", "-o", str(png)]) == 0
    _png_ok(png)
    assert main(["animate", str(result), "--fps", "2", "--size", "400x300"]) == 0
    from PIL import Image

    film = Image.open(tmp_path / "fmpy_out.gif")
    assert film.size == (400, 300) and film.n_frames == int(DEMO_STOP * 2) + 1
