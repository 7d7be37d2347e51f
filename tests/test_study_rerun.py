"""A study's row rerun alone, its ``railcart simulate`` line, units in runs.parquet, an SSP as a base.

Truth: the study's own record. ``railcart sweep STUDY --run N`` and the line stored in runs.parquet
must give the figures of that row exactly, and the rerun and the line the same rows (they are two
ways to the same scenario: the run's, and the base file with --set items).
"""

from __future__ import annotations

import math
import shlex
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

import railcart
from railcart.cli import main
from railcart.cosim.presentation import jobs
from railcart.cosim.results.report import FIGURES
from railcart.cosim.results.result import read_csv
from railcart.fmi import ssp
from railcart.study import rerun, spec, store

DATA = Path(__file__).parent / "data"


def _sweep(st, folder, fmu_dir=None):
    return railcart.sweep(st, output=folder, fmu_dir=fmu_dir, workers=1, progress=False, plots=False,
                          log=lambda *a: None)


def _figures_of_line(line: str, tmp_path: Path, fmu_dir: Path | None, k: int) -> dict:
    """The line run as the command line runs it (main), and its figures (jobs.simulate, the same
    arguments); the result file's rows."""
    args = shlex.split(line)
    assert args[:2] == ["railcart", "simulate"]
    extra = ["--fmu-dir", str(fmu_dir)] if fmu_dir is not None else []
    out = tmp_path / f"line_{k}.csv"
    assert main([*args[1:], "-o", str(out), *extra]) == 0
    items = [a.removeprefix("--set=") for a in args[3:]]
    job = jobs.simulate(args[2], settings=items, output=tmp_path / f"line_{k}b.csv", fmu_dir=fmu_dir,
                        log=lambda *a: None)
    (name,) = job.summaries
    return job.summaries[name].figures(), read_csv(out)


def _same_figures(a: dict, row) -> None:
    for f in FIGURES:
        x, y = float(a[f]), float(row[f])
        assert x == y or (math.isnan(x) and math.isnan(y)), (f, x, y)


@pytest.mark.parametrize("study", ["study_rerun.toml", "study_rerun_schedule.toml"])
def test_every_row_has_a_simulate_line_that_gives_its_figures_and_run_n_reruns_it(fmu_dir, tmp_path, study,
                                                                                   capsys):
    st = spec.load(DATA / study)
    folder = tmp_path / "study"
    df = _sweep(st, folder, fmu_dir)
    assert len(df) == len(st.runs) and set(df["status"]) == {"ok"}
    if study == "study_rerun.toml":  # the base's changes as --set items on the shipped scenario
        assert df["simulate"].str.startswith("railcart simulate full_cycle --set=cart.b6=20000.0").all()
    else:  # the replaced schedule: from the folder's base.toml
        assert df["simulate"].str.contains(str(folder / "base.toml"), regex=False).all()
    n = len(st.runs) - 1
    row = df[df["run"] == n].iloc[0]
    figures, line_rows = _figures_of_line(row["simulate"], tmp_path, fmu_dir, n)
    _same_figures(figures, row)
    # --run N alone: the same figures (checked against runs.parquet by the command), and the rows
    # of the line
    result = tmp_path / "rerun.csv"
    assert main(["sweep", str(DATA / study), "--run", str(n), "-o", str(folder), "--result", str(result),
                 "--fmu-dir", str(fmu_dir)]) == 0
    out = capsys.readouterr().out
    assert f"the figures equal those of run {n} in {folder / 'runs.parquet'}" in out
    assert row["simulate"] in out
    rows = read_csv(result)
    assert list(rows) == list(line_rows) and len(rows["time"]) > 1000
    for c in rows:
        assert np.array_equal(rows[c], line_rows[c]), c


def test_a_rerun_whose_figures_differ_from_the_record_is_an_error(fmu_dir, tmp_path):
    st = spec.load(DATA / "study_rerun.toml")
    folder = tmp_path / "study"
    _sweep(st, folder, fmu_dir)
    other = spec.loads((DATA / "study_rerun.toml").read_text().replace("b6 = 20000.0", "b6 = 30000.0"),
                       str(DATA / "study_rerun.toml"))
    with pytest.raises(spec.StudyError, match="run 0: the figures .* differ from"):
        rerun.rerun(other, 0, folder=folder, output=tmp_path / "r.csv", fmu_dir=fmu_dir, log=lambda *a: None)
    with pytest.raises(spec.StudyError, match="has no run 9 .runs 0 to 3."):
        rerun.rerun(st, 9, folder=folder, fmu_dir=fmu_dir, log=lambda *a: None)


def test_runs_parquet_and_the_plots_carry_units(fmu_dir, tmp_path, monkeypatch):
    st = spec.load(DATA / "study_rerun.toml")
    schema = store.schema(st)
    units = {f.name: (f.metadata or {}).get(b"unit", b"").decode() for f in schema}
    assert units["cart.m2"] == "kg" and units["initial.q[6]"] == "rad" and units["t_end"] == "s"
    assert all(units[f] == FIGURES[f][0] for f in FIGURES)
    assert units["status"] == "" and units["simulate"] == ""
    folder = tmp_path / "study"
    _sweep(st, folder, fmu_dir)
    (part,) = (folder / "runs.parquet").glob("*.parquet")  # compacted: one part
    written = pq.read_schema(part)
    assert written.field("cart.m2").metadata[b"unit"] == b"kg"
    assert written.field("peak_coupling").metadata[b"unit"] == b"N.m"
    assert pq.read_table(folder / "runs.parquet").schema.field("swing_max").metadata[b"unit"] == b"deg"
    assert rerun.label("cart.m2") == "cart.m2 (kg)" and rerun.label("motors.travel.n_0") == \
        "motors.travel.n_0 (rpm)"
    assert rerun.label("schedule.travel stop.travel_brake") == "schedule.travel stop.travel_brake (N.m)"
    assert rerun.label("motors.travel.preset") == "motors.travel.preset"
    # the plots' axes: the parameters and the figures with their units
    from railcart.study import plots

    labels = set()
    save = plots._save

    def recording(fig, path):
        labels.update(t for ax in fig.axes for t in (ax.get_xlabel(), ax.get_ylabel(), ax.get_title()))
        save(fig, path)

    monkeypatch.setattr(plots, "_save", recording)
    df = pq.read_table(folder / "runs.parquet").to_pandas()
    assert plots.make(st, df, folder)
    assert {"cart.m2 (kg)", "initial.q[6] (rad)", "peak_coupling (N.m)", "swing_max (deg)"} <= labels


def test_an_ssp_as_the_base_of_a_study(fmu_dir, tmp_path, capsys):
    archive = fmu_dir / ssp.ARCHIVE
    st = spec.with_base(DATA / "study_ssp_base.toml", archive)
    assert st.base.path == archive and st.base.cart["W"] == 3100.0 and st.base.stop_time == 2.0
    folder = tmp_path / "study"
    df = _sweep(st, folder)  # the SSP's own FMUs
    assert set(df["status"]) == {"ok"} and df["cart.m2"].tolist() == [8000.0, 12000.0]
    row = df.iloc[1]
    assert row["simulate"].startswith(f"railcart simulate {archive} --set=simulation.stop_time=2.0")
    figures, _ = _figures_of_line(row["simulate"], tmp_path, None, 1)
    _same_figures(figures, row)
    assert main(["sweep", str(DATA / "study_ssp_base.toml"), "--base", str(archive), "--run", "0",
                 "-o", str(folder), "--result", str(tmp_path / "r0.csv")]) == 0
    assert "the figures equal those of run 0" in capsys.readouterr().out
    with pytest.raises(spec.StudyError, match="brings its own FMUs"):
        _sweep(st, tmp_path / "other", fmu_dir)
