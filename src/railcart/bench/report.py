"""What a benchmark run found, as Markdown: the tables, the ratios, the targets with met/missed.

Reads a ``Report`` (filled by ``railcart.bench.measure``); every figure is looked up by its key
(``railcart.bench.keys``); nothing here measures.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import keys as K
from .harness import RTOL, Measurement
from .hosts import LIBCOSIM_SETTINGS

# targets of issue 5 (the 2-core machine)
TARGET_RAILCART_OVER_FLOOR = 3.0  # at most, at 1 ms
TARGET_RTF = {1e-3: 25.0, 1e-2: 200.0}  # at least, full co-simulation of 30 s (also issue 9)
TARGET_COSIM_OVER_BASELINE = 2.0  # at most, at 10 ms
TARGET_FLAT = 1.2  # cost per simulated second, 300 s / 10 s: at most this (flat within 20 %)
# targets of issue 9
TARGET_C_HOST = 1.5  # RailCart.fmu step from a C host / the C stepper alone, at 1 ms: at most
TARGET_CTYPES = 2.0  # the same through ctypes from Python: at most
TARGET_LIBCOSIM = 60.0  # x real time at 1 ms: at least
TARGET_COSIM_OVER_STEPPER = 4.0  # co-simulation step / C stepper alone at 1 ms: at most
# targets of issue 16 (the standalone FMUs)
TARGET_INIT_MS = 1.0  # fmi2Instantiate to the end of fmi2ExitInitializationMode: at most
TARGET_STANDALONE_STEP = 1.1  # a step from a C host / the C stepper alone: at most
TARGET_KB_PER_INSTANCE = 200.0  # resident memory an initialized instance adds: at most
TARGET_FRESH_RUN = 0.6  # s, a fresh `railcart simulate paper_start_lifting --stop-time 0.01`: at most
# targets of issue 17 (studies at scale)
TARGET_STUDY_SPEEDUP = 1.8  # a 64-run study of 10 s runs, 2 workers against 1: at least
TARGET_STUDY = (64, 10.0)  # the study the target is for (runs, s simulated each)


@dataclass
class Report:
    rows: dict[str, Measurement] = field(default_factory=dict)
    errors: dict[str, dict[str, float]] = field(default_factory=dict)  # row key -> signal -> error
    memory: dict[str, dict] = field(default_factory=dict)
    info: dict[str, str] = field(default_factory=dict)
    round_ratios: list[float] = field(default_factory=list)  # RailCart 1 ms / floor, per round (wall)
    identical: dict[str, bool] = field(default_factory=dict)  # C host and C stepper end alike, per key
    same_rows: dict[str, bool] = field(default_factory=dict)  # C stream's table == Python stream's, per key
    finals: dict[str, list[float]] = field(default_factory=dict)  # end values of the path runs, per key
    results: dict[float, object] = field(default_factory=dict)  # step -> the co-simulation's Result
    study: dict = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)
    loads: dict[str, tuple[str, str]] = field(default_factory=dict)  # table -> load before, after
    #: the standalone FMUs beside the pythonfmu ones: {"init_us", "kb_per_instance", "fresh_s"} per build
    standalone: dict[str, dict[str, float]] = field(default_factory=dict)

    def add(self, key: str, row: Measurement) -> Measurement:
        self.rows[key] = row
        return row

    def get(self, kind: str, h: float | None = None, path: str | None = None,
            setting: str | None = None) -> Measurement | None:
        return self.rows.get(K.key(kind, h, path, setting))

    def targets(self) -> dict[str, list[tuple[str, str, str]]]:
        return {"issue 5": verdicts_issue5(self), "issue 9": verdicts_issue9(self),
                "issue 16": verdicts_issue16(self), "issue 17": verdicts_issue17(self)}

    def to_json(self) -> dict:
        return {"info": self.info, "rows": {k: r.to_json() for k, r in self.rows.items()},
                "errors": self.errors, "memory": self.memory, "round_ratios": self.round_ratios,
                "identical": self.identical, "same_rows": self.same_rows, "finals": self.finals,
                "study": self.study, "notes": self.notes, "loads": self.loads, "standalone": self.standalone,
                "targets": self.targets()}

    def write_json(self, path: str | Path) -> None:
        from railcart.files import write_text

        write_text(Path(path), json.dumps(self.to_json(), indent=1, default=str))


def _verdict(ok: bool | None, by: str) -> str:
    if ok is None:
        return "not measured"
    return "met" if ok else f"MISSED ({by})"


def _ratio(a: Measurement | None, b: Measurement | None, cpu: bool = False) -> float:
    if a is None or b is None:
        return math.nan
    return (a.us_step_cpu / b.us_step_cpu) if cpu else (a.us_step / b.us_step)


def equal_accuracy_baseline(rep: Report, h: float = 1e-2) -> tuple[float, Measurement]:
    """The cheapest baseline whose max error is at most the co-simulation's at step h."""
    target = rep.errors[K.key(K.COSIM, h, K.HOT)]["max"]
    rtols = sorted({float(k.split()[-1]) for k in rep.rows if k.startswith(K.BASELINE + " rtol")})
    cands = [(rep.rows[K.baseline(r)], r) for r in rtols if rep.errors[K.baseline(r)]["max"] <= target]
    if not cands:
        return RTOL, rep.rows[K.baseline(RTOL)]
    row, r = min(cands, key=lambda c: c[0].wall)
    return r, row


def verdicts_issue5(rep: Report) -> list[tuple[str, str, str]]:
    r = rep.rows
    out = []
    rc1, fl = rep.get(K.FMU_FMPY, 1e-3, K.HOT), rep.get(K.FLOOR)
    best = _ratio(rc1, fl)
    ratio = float(np.median(rep.round_ratios)) if rep.round_ratios else best
    target = TARGET_RAILCART_OVER_FLOOR
    out.append((f"RailCart step (set 4, doStep, get 2; fmpy) at 1 ms <= {target:g} x floor step",
                f"{ratio:.2f} x: median of the per-round ratios "
                f"({', '.join(f'{x:.2f}' for x in rep.round_ratios)}); best rounds {best:.2f} x",
                _verdict(ratio <= target, f"{ratio / target:.2f} x over")))
    for h, target in TARGET_RTF.items():
        row = rep.get(K.COSIM, h, K.HOT)
        out.append((f"co-simulation of {row.sim:g} s at {h * 1e3:g} ms >= {target:g} x real time",
                    f"{row.rtf:.2f} x (the whole run; the stepping loop {row.rtf_loop:.1f} x; per CPU second "
                    f"{row.sim / row.cpu:.2f} x)",
                    _verdict(row.rtf >= target, f"{target / row.rtf:.2f} x too slow")))
    c10, b = rep.get(K.COSIM, 1e-2, K.HOT), r[K.baseline(RTOL)]
    cb, cb_cpu = c10.wall / b.wall, c10.cpu / b.cpu
    eb, ec = rep.errors[K.baseline(RTOL)]["max"], rep.errors[K.key(K.COSIM, 1e-2, K.HOT)]["max"]
    out.append((f"co-simulation at 10 ms <= {TARGET_COSIM_OVER_BASELINE:g} x baseline (LSODA rtol {RTOL:g})",
                f"{cb:.2f} x (CPU {cb_cpu:.2f} x); max errors: co-simulation {ec:.1e}, baseline {eb:.1e}",
                _verdict(cb <= TARGET_COSIM_OVER_BASELINE, f"{cb / TARGET_COSIM_OVER_BASELINE:.2f} x over")))
    rt, eq = equal_accuracy_baseline(rep)
    ce = c10.wall / eq.wall
    out.append(("the same at equal accuracy (the cheapest baseline rtol whose error is <= the "
                "co-simulation's)",
                f"rtol {rt:g}: {ce:.2f} x", _verdict(ce <= TARGET_COSIM_OVER_BASELINE,
                                                     f"{ce / TARGET_COSIM_OVER_BASELINE:.2f} x over")))
    ms, ml = rep.memory["short"], rep.memory["long"]
    ls, ll = ms["loop_cpu"] / ms["t_end"], ml["loop_cpu"] / ml["t_end"]
    ws, wl = ms["wall"] / ms["t_end"], ml["wall"] / ml["t_end"]
    out.append((f"cost per simulated second flat from {ms['t_end']:g} s to {ml['t_end']:g} s "
                f"(at 10 ms; ratio <= {TARGET_FLAT:g})",
                f"stepping loop {ls * 1e3:.1f} -> {ll * 1e3:.1f} CPU ms per simulated s ({ll / ls:.2f} x); "
                f"whole run with its setup {ws * 1e3:.0f} -> {wl * 1e3:.0f} wall ms ({wl / ws:.2f} x)",
                _verdict(ll / ls <= TARGET_FLAT, f"{ll / ls:.2f} x")))
    thin = rep.memory["long, recorded every 1 s"]

    def grow(m):  # MB from the first to the last communication point
        return (m["rss_loop_end_kb"] - m["rss_loop_start_kb"]) / 1024

    per_row = grow(ml) * 2**20 / ml["rows"]
    table_row = ml["table_bytes"] / ml["rows"]
    ok = grow(thin) <= 2.0  # MB: with the recording thinned out, no growth beyond noise
    out.append(("memory does not grow beyond the recorded results",
                f"RSS during the stepping loop grows {grow(ms):.1f} MB ({ms['t_end']:g} s), "
                f"{grow(ml):.1f} MB ({ml['t_end']:g} s, {ml['rows']} rows: {per_row:.0f} B per recorded row, "
                f"the final table keeps {table_row:.0f} B), {grow(thin):.1f} MB ({thin['t_end']:g} s "
                f"recorded every 1 s); peak RSS {ms['peak_kb'] / 1024:.0f} / {ml['peak_kb'] / 1024:.0f} / "
                f"{thin['peak_kb'] / 1024:.0f} MB",
                _verdict(ok, f"{grow(thin):.1f} MB growth with the recording thinned out")))
    return out


def verdicts_issue9(rep: Report) -> list[tuple[str, str, str]]:
    """The targets of issue 9. The cost ratios of a step are judged on CPU time (the machine is
    shared: wall time counts other processes' turns), the real-time factors on wall time."""
    out = []
    sc1 = rep.get(K.STEPPER_C, 1e-3)
    sp1 = rep.get(K.STEPPER_CTYPES, 1e-3)
    fc1, ft1 = rep.get(K.FMU_C, 1e-3, K.HOT), rep.get(K.FMU_CTYPES, 1e-3, K.HOT)

    def cost(row: Measurement | None, target: float, extra: str = "") -> tuple[str, str]:
        x = _ratio(row, sc1, True)
        if math.isnan(x):
            return "-", _verdict(None, "")
        return (f"{x:.2f} x in CPU time ({row.us_step_cpu:.2f} against {sc1.us_step_cpu:.2f} µs); wall "
                f"{_ratio(row, sc1):.2f} x ({row.us_step:.2f} against {sc1.us_step:.2f} µs){extra}",
                _verdict(x <= target, f"{x / target:.2f} x over"))

    same = rep.identical.get(K.key(K.FMU_C, 1e-3, K.HOT))
    out.append((f"RailCart.fmu step (set 4, doStep, get 2) from a C host at 1 ms <= {TARGET_C_HOST:g} x the "
                "C stepper alone (from C)", *cost(fc1, TARGET_C_HOST, f"; same end state: {same}")))
    vs_ctypes = f"; against the stepper through ctypes {_ratio(ft1, sp1, True):.2f} x" if sp1 and ft1 else ""
    out.append((f"the same through ctypes from Python <= {TARGET_CTYPES:g} x the C stepper alone",
                *cost(ft1, TARGET_CTYPES, vs_ctypes)))
    for h, target in TARGET_RTF.items():
        row = rep.get(K.COSIM, h, K.HOT)
        out.append((f"co-simulation of the paper's case (fmpy master) at {h * 1e3:g} ms >= {target:g} x "
                    "real time",
                    f"{row.rtf:.1f} x (the stepping loop {row.rtf_loop:.1f} x, {row.us_step:.1f} µs per "
                    f"step; per CPU second {row.sim / row.cpu:.1f} x)",
                    _verdict(row.rtf >= target, f"{target / row.rtf:.2f} x too slow")))
    lc, nw = rep.get(K.LIBCOSIM, 1e-3, K.HOT, "default"), rep.get(K.LIBCOSIM, 1e-3, K.HOT, "no worker")
    text = "-"
    if lc is not None:
        text = f"{lc.rtf:.1f} x ({lc.us_step:.1f} µs per step, {lc.note.split(',')[0]})"
        if nw is not None:
            text += (f"; without libcosim's worker thread (diagnostic) {nw.rtf:.1f} x ({nw.us_step:.1f} µs); "
                     "libcosimpy has no setting for it")
    out.append((f"the same system in libcosim at 1 ms >= {TARGET_LIBCOSIM:g} x real time", text,
                _verdict(None if lc is None else lc.rtf >= TARGET_LIBCOSIM,
                         f"{TARGET_LIBCOSIM / lc.rtf:.2f} x too slow" if lc else "")))
    c1, fl1 = rep.get(K.COSIM, 1e-3, K.HOT), rep.get(K.FMI_CALLS, 1e-3, K.HOT)
    extra = []
    py1, bare1 = rep.rows.get(K.stream_key("python", 1e-3, None)), rep.rows.get(K.bare_c_key(1e-3))
    if py1 is not None and sc1 is not None:
        extra.append(f"the stretches in Python (RAILCART_STREAM=python) {_ratio(py1, sc1, True):.2f} x")
    if bare1 is not None and sc1 is not None:
        extra.append(f"the bare C host {_ratio(bare1, sc1, True):.2f} x")
    if fl1 and sc1:
        extra.append(f"the FMI calls alone from Python {_ratio(fl1, sc1, True):.2f} x")
    out.append((f"a co-simulation step <= {TARGET_COSIM_OVER_STEPPER:g} x the C stepper alone at 1 ms "
                "(run()'s default: the stretches in C)",
                *cost(c1, TARGET_COSIM_OVER_STEPPER, "; " + ", ".join(extra) if extra else "")))
    return out


def verdicts_issue16(rep: Report) -> list[tuple[str, str, str]]:
    """The targets of issue 16: the standalone FMUs against the pythonfmu ones and the C stepper."""
    sa, py = rep.standalone.get("standalone", {}), rep.standalone.get("pythonfmu", {})

    def figure(key: str, scale: float, fmt: str, unit: str, target: float, what: str):
        x = sa.get(key)
        text = "-" if x is None else f"{x * scale:{fmt}} {unit}"
        if key in py:
            text += f" (pythonfmu FMU: {py[key] * scale:{fmt}} {unit})"
        return what, text, _verdict(None if x is None else x * scale <= target, "over")

    fc, st = rep.get(K.FMU_C, 1e-3, None, "standalone"), rep.get(K.STEPPER_C, 1e-3, None, "standalone")
    ratio = _ratio(fc, st, True) if fc and st else math.nan
    same = rep.identical.get(K.key(K.FMU_C, 1e-3, None, "standalone"))
    return [
        figure("init_us", 1e-3, ".3f", "ms", TARGET_INIT_MS, "standalone RailCart.fmu: fmi2Instantiate + "
               f"initialization <= {TARGET_INIT_MS:g} ms (the first instance in a C host)"),
        (f"a standalone step from a C host at 1 ms <= {TARGET_STANDALONE_STEP:g} x the C stepper alone",
         f"{ratio:.3f} x (CPU); same end state: {same}",
         _verdict(None if math.isnan(ratio) else ratio <= TARGET_STANDALONE_STEP, "over")),
        figure("kb_per_instance", 1.0, ".1f", "kB", TARGET_KB_PER_INSTANCE,
               f"memory per standalone instance <= {TARGET_KB_PER_INSTANCE:g} kB"),
        figure("fresh_s", 1.0, ".2f", "s", TARGET_FRESH_RUN, "a fresh `railcart simulate paper_start_lifting "
               f"--stop-time 0.01 --fmus standalone` <= {TARGET_FRESH_RUN:g} s wall"),
    ]


def verdicts_issue17(rep: Report) -> list[tuple[str, str, str]]:
    """The target of issue 17: a 64-run study of 10 s runs on 2 Dask workers against 1."""
    s = rep.study
    what = (f"a {TARGET_STUDY[0]}-run study of {TARGET_STUDY[1]:g} s runs ({K.STUDY}) on 2 Dask workers "
            f">= {TARGET_STUDY_SPEEDUP:g} x as fast as on 1")
    w = {int(n): t for n, t in s.get("walls", {}).items()}
    if 1 not in w or 2 not in w:
        return [(what, "-", _verdict(None, ""))]
    ratio = w[1] / w[2]
    text = f"{ratio:.2f} x ({w[1]:.2f} s / {w[2]:.2f} s, {s['runs']} runs of {s.get('stop_time', 0):g} s)"
    if (s["runs"], s.get("stop_time")) != TARGET_STUDY:
        return [(what, text + ": another study (--quick)", _verdict(None, ""))]
    plain = {int(n): t for n, t in s.get("plain", {}).items()}
    if 1 in plain and 2 in plain:  # what the machine allows: the same runs in plain processes
        text += f"; this machine's ceiling {plain[1] / plain[2]:.2f} x (plain processes, no Dask)"
    short = f"{TARGET_STUDY_SPEEDUP / ratio:.2f} x short"
    return [(what, text, _verdict(ratio >= TARGET_STUDY_SPEEDUP, short))]


# ---- output -----------------------------------------------------------------------------------------
def _f(x: float | None, fmt: str) -> str:
    return "-" if x is None or not math.isfinite(x) else format(x, fmt)


ROW_HEADER = ["| measurement | steps | wall s | CPU/wall | µs per comm. step | CPU µs per comm. step | "
              "µs per doStep | real-time factor | load (1 min) |",
              "|---|---:|---:|---:|---:|---:|---:|---:|---:|"]


def _line(row: Measurement) -> str:
    load = row.load.split()[2].rstrip(",") if row.load.startswith("load average") else "-"
    return (f"| {row.name} | {row.steps or '-'} | {row.wall:.3f} | {row.cpu / row.wall:.2f} | "
            f"{_f(row.us_step, '.2f')} | {_f(row.us_step_cpu, '.2f')} | {_f(row.us_dostep, '.2f')} | "
            f"{_f(row.rtf, '.2f')} | {load} |")


def _load_line(rep: Report, *tables: str) -> str:
    spans = [f"{t}: {rep.loads[t][0]} -> {rep.loads[t][1]}" for t in tables if t in rep.loads]
    return "Load (os.getloadavg) before -> after: " + "; ".join(spans) if spans else ""


def table(rep: Report) -> str:
    """The results as Markdown tables and lists."""
    main = [k for k in rep.rows if not k.endswith((" paths", " streams"))]
    lines = [*ROW_HEADER, *[_line(rep.rows[k]) for k in main], "",
             _load_line(rep, "step", "cosim", "baseline")]
    lines += ["", "Ratios (same run; wall, CPU in brackets; the short rows are each the least disturbed "
                  "of the rounds):", *ratios(rep)]
    notes = [f"- {row.name}: {row.note}" for k, row in rep.rows.items() if row.note and k in main]
    if notes:
        lines += ["", "Notes:", *notes, *[f"- {n}" for n in rep.notes]]
    lines += ["", f"Accuracy: max |x - x_ref| / max |x_ref| on the 10 ms grid against the tight reference "
                  f"({rep.rows[K.REFERENCE].name.split(': ', 1)[-1]}):", ""]
    lines += ["| run | " + " | ".join(K.ACCURACY_SIGNALS) + " | max |",
              "|---|" + "---:|" * (len(K.ACCURACY_SIGNALS) + 1)]
    for key, err in rep.errors.items():
        name = rep.rows[key].name if key in rep.rows else key
        cells = " | ".join(f"{err[s]:.1e}" for s in (*K.ACCURACY_SIGNALS, "max"))
        lines.append(f"| {name} | {cells} |")
    lines += ["", "Memory and cost per simulated second (co-simulation at 10 ms, each in a fresh process; "
                  "peak RSS: VmHWM of /proc/self/status):", "",
              "| run | simulated s | rows x columns | table MB | RSS before the run MB | RSS at the first / "
              "last communication point MB | peak RSS MB | wall s (whole run) | wall ms per simulated s | "
              "loop CPU ms per simulated s | load (1 min) |",
              "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for key, m in rep.memory.items():
        lines.append(f"| {key} | {m['t_end']:g} | {m['rows']} x {m['columns']} | "
                     f"{m['table_bytes'] / 2**20:.1f} | {m['rss_before_kb'] / 1024:.0f} | "
                     f"{m['rss_loop_start_kb'] / 1024:.0f} / {m['rss_loop_end_kb'] / 1024:.0f} | "
                     f"{m['peak_kb'] / 1024:.0f} | {m['wall']:.1f} | "
                     f"{m['wall'] / m['t_end'] * 1e3:.0f} | {m['loop_cpu'] / m['t_end'] * 1e3:.1f} | "
                     f"{m.get('load', '-').split()[2].rstrip(',') if 'load' in m else '-'} |")
    lines += ["", _load_line(rep, "memory")]
    targets = rep.targets()
    lines += ["", "Targets (issue 5):", "", "| target | measured | verdict |", "|---|---|---|"]
    lines += [f"| {a} | {b} | {c} |" for a, b, c in targets["issue 5"]]
    lines += ["", "Targets (issue 9):", "", "| target | measured | verdict |", "|---|---|---|"]
    lines += [f"| {a} | {b} | {c} |" for a, b, c in targets["issue 9"]]
    lines += ["", "Targets (issue 16, the standalone FMUs; the pythonfmu FMU's figure in brackets):", "",
              "| target | measured | verdict |", "|---|---|---|"]
    lines += [f"| {a} | {b} | {c} |" for a, b, c in targets["issue 16"]]
    lines += ["", "Targets (issue 17, studies at scale):", "", "| target | measured | verdict |",
              "|---|---|---|"]
    lines += [f"| {a} | {b} | {c} |" for a, b, c in targets["issue 17"]]
    lines += ["", *streams_table(rep), "", *paths_table(rep), "", *libcosim_table(rep), "", *study_lines(rep)]
    return "\n".join(lines)


def ratios(rep: Report) -> list[str]:
    g = rep.get
    out = [f"- RailCart/floor (set, doStep, get; fmpy) at 1 ms, per round: "
           f"{', '.join(f'{x:.2f}' for x in rep.round_ratios)}"]
    f1, f10, fl = g(K.FMU_FMPY, 1e-3, K.HOT), g(K.FMU_FMPY, 1e-2, K.HOT), g(K.FLOOR)
    out.append(f"- RailCart/floor (fmpy) at 1 ms, best rounds: {_ratio(f1, fl):.2f} "
               f"({_ratio(f1, fl, True):.2f}); at 10 ms: {_ratio(f10, fl):.2f} ({_ratio(f10, fl, True):.2f})")
    for h in K.STEPS:
        ms = f"{h * 1e3:g} ms"
        sc, sp = g(K.STEPPER_C, h), g(K.STEPPER_CTYPES, h)
        fc, ft, ff = g(K.FMU_C, h, K.HOT), g(K.FMU_CTYPES, h, K.HOT), g(K.FMU_FMPY, h, K.HOT)
        out.append(f"- {ms}: RailCart.fmu from C / C stepper from C {_ratio(fc, sc):.2f} "
                   f"({_ratio(fc, sc, True):.2f}); through ctypes / C stepper from C {_ratio(ft, sc):.2f} "
                   f"({_ratio(ft, sc, True):.2f}), / C stepper through ctypes {_ratio(ft, sp):.2f} "
                   f"({_ratio(ft, sp, True):.2f}); through fmpy / through ctypes {_ratio(ff, ft):.2f}")
    b = rep.rows[K.baseline(RTOL)]
    c1, c10 = g(K.COSIM, 1e-3, K.HOT), g(K.COSIM, 1e-2, K.HOT)
    rt, eq = equal_accuracy_baseline(rep)
    out += [f"- co-simulation/baseline (LSODA rtol {RTOL:g}): 1 ms {c1.wall / b.wall:.2f} "
            f"({c1.cpu / b.cpu:.2f}); 10 ms {c10.wall / b.wall:.2f} ({c10.cpu / b.cpu:.2f})",
            f"- co-simulation at 10 ms / baseline at equal accuracy (rtol {rt:g}): {c10.wall / eq.wall:.2f} "
            f"({c10.cpu / eq.cpu:.2f})",
            f"- co-simulation communication step / (3 x floor step): 1 ms "
            f"{c1.us_step / (3 * fl.us_step):.2f}; 10 ms {c10.us_step / (3 * fl.us_step):.2f}",
            f"- co-simulation communication step / RailCart.fmu alone step (fmpy): 1 ms "
            f"{_ratio(c1, f1):.2f}; 10 ms {_ratio(c10, f10):.2f}"]
    a1, a10 = g(K.FMI_CALLS, 1e-3, K.HOT), g(K.FMI_CALLS, 1e-2, K.HOT)
    out.append(f"- co-simulation step / the FMI calls alone (the master's own share): 1 ms "
               f"{_ratio(c1, a1):.2f} ({_ratio(c1, a1, True):.2f}); 10 ms {_ratio(c10, a10):.2f} "
               f"({_ratio(c10, a10, True):.2f})")
    b1, b10 = rep.rows.get(K.bare_c_key(1e-3)), rep.rows.get(K.bare_c_key(1e-2))
    if b1 is not None and b10 is not None:
        out.append(f"- co-simulation step / the bare C host (the FMI calls alone in C; the C stream's own "
                   f"share): 1 ms {_ratio(c1, b1):.2f} ({_ratio(c1, b1, True):.2f}); 10 ms "
                   f"{_ratio(c10, b10):.2f} ({_ratio(c10, b10, True):.2f})")
    s1, s10 = g(K.STEPPER_C, 1e-3), g(K.STEPPER_C, 1e-2)
    out.append(f"- co-simulation step / C stepper alone (from C): 1 ms {_ratio(c1, s1):.2f} "
               f"({_ratio(c1, s1, True):.2f}); 10 ms {_ratio(c10, s10):.2f} ({_ratio(c10, s10, True):.2f})")
    lc1, nw1 = g(K.LIBCOSIM, 1e-3, K.HOT, "default"), g(K.LIBCOSIM, 1e-3, K.HOT, "no worker")
    if lc1 is not None:
        out.append(f"- libcosim step / fmpy master step (loop): 1 ms {_ratio(lc1, c1):.2f}; libcosim "
                   f"default / without its worker thread: {_ratio(lc1, nw1):.2f} "
                   f"({_ratio(lc1, nw1, True):.2f})")
    return out


def streams_table(rep: Report) -> list[str]:
    """The master's stretches in Python against in C, the bare C host and the C stepper alone."""
    if not any(k.endswith(" streams") for k in rep.rows):
        return []
    lines = ["The master's stream: the plain stretches in Python (RAILCART_STREAM=python) against in C "
             "(cosim.cstream, run()'s default), the bare C host (the FMI calls alone in a C loop) and the "
             "C stepper alone (from C), the paper's case, interleaved rounds, the least disturbed kept; "
             "µs per communication step, wall (CPU), setup excluded; x real time of the loop (of the whole "
             "run):",
             "", "| h | recorded | Python stream | x real time | C stream | x real time | Python / C (CPU) | "
             "same rows | bare C host | C stepper alone | C stream / C stepper (CPU) | Python stream / C "
             "stepper (CPU) | load (1 min) Python / C |",
             "|---|---|---:|---:|---:|---:|---:|---|---:|---:|---:|---:|---|"]

    def us(r: Measurement | None) -> str:
        return "-" if r is None else f"{r.us_step:.2f} ({r.us_step_cpu:.2f})"

    def rtf(r: Measurement | None) -> str:
        return "-" if r is None else f"{r.rtf_loop:.1f} ({r.rtf:.1f})"

    def load(r: Measurement | None) -> str:
        return r.load.split()[2].rstrip(",") if r is not None and r.load.startswith("load average") else "-"

    for h, interval in K.STREAM_CASES:
        py = rep.rows.get(K.stream_key("python", h, interval))
        c = rep.rows.get(K.stream_key("c", h, interval))
        bare, st = rep.rows.get(K.bare_c_key(h)), rep.get(K.STEPPER_C, h)
        same = rep.same_rows.get(K.stream_key("c", h, interval))
        what = "every step" if not interval else f"every {interval * 1e3:g} ms"
        lines.append(f"| {h * 1e3:g} ms | {what} | {us(py)} | {rtf(py)} | {us(c)} | {rtf(c)} | "
                     f"{_f(_ratio(py, c, True), '.2f')} | {'-' if same is None else same} | {us(bare)} | "
                     f"{us(st)} | {_f(_ratio(c, st, True), '.2f')} | {_f(_ratio(py, st, True), '.2f')} | "
                     f"{load(py)} / {load(c)} |")
    return [*lines, "", _load_line(rep, "streams")]


def paths_table(rep: Report) -> list[str]:
    """The native hot path against the Python path, measured in fresh processes side by side."""
    pairs = []
    for kind in (K.FMU_FMPY, K.FMU_CTYPES, K.FMU_C, K.COSIM, K.LIBCOSIM):
        for h in K.STEPS:
            hot, py = rep.get(kind, h, K.HOT, "paths"), rep.get(kind, h, K.PYTHON, "paths")
            if hot is not None and py is not None:
                same = rep.finals.get(K.key(kind, h, K.HOT, "paths"))
                same = "-" if same is None else str(same == rep.finals.get(K.key(kind, h, K.PYTHON, "paths")))
                pairs.append((hot, py, same))
    if not pairs:
        return []
    lines = ["The native hot path against the Python path (RAILCART_HOT_PATH=0: every FMI call in Python), "
             "each in fresh processes, alternating, the least disturbed round kept; µs per step, wall "
             "(CPU):",
             "", "| measurement | steps | hot path | Python path | Python / hot (CPU) | hot path x real "
             "time | Python path x real time | same end state | load (1 min) hot / Python |",
             "|---|---:|---:|---:|---:|---:|---:|---|---|"]
    for hot, py, same in pairs:
        name = hot.name.replace(", Python path", "")
        lines.append(f"| {name} | {hot.steps} | {hot.us_step:.2f} ({hot.us_step_cpu:.2f}) | "
                     f"{py.us_step:.2f} ({py.us_step_cpu:.2f}) | {py.us_step_cpu / hot.us_step_cpu:.1f} | "
                     f"{hot.rtf_loop:.1f} | "
                     f"{py.rtf_loop:.1f} | {same} | "
                     f"{hot.load.split()[2].rstrip(',')} / {py.load.split()[2].rstrip(',')} |")
    return [*lines, "", _load_line(rep, "paths")]


def libcosim_table(rep: Report) -> list[str]:
    rows = [(s, rep.get(K.LIBCOSIM, 1e-3, K.HOT, s)) for s in LIBCOSIM_SETTINGS]
    rows = [(s, r) for s, r in rows if r is not None]
    if not rows:
        return []
    lines = ["Where libcosim spends its time (the paper's case at 1 ms, each setting in a fresh process):",
             "", "| setting | what it changes | µs per step | CPU µs per step | x real time | context "
             "switches per step | load (1 min) |", "|---|---|---:|---:|---:|---:|---|"]
    for s, r in rows:
        sw = r.note.split(" context")[0]
        lines.append(f"| {s} | {LIBCOSIM_SETTINGS[s]} | {r.us_step:.2f} | {r.us_step_cpu:.2f} | "
                     f"{r.rtf:.1f} | {sw} | {r.load.split()[2].rstrip(',')} |")
    return lines


def study_lines(rep: Report) -> list[str]:
    s = rep.study
    if not s:
        return []
    if "skipped" in s:
        return [f"Parameter study on Dask ({K.STUDY}): skipped: {s['skipped']}"]
    w = {int(n): t for n, t in s["walls"].items()}
    base = w.get(min(w))
    rounds = {int(n): r for n, r in s.get("rounds", {}).items()}
    batches = {int(n): b for n, b in s.get("batches", {}).items()}

    def one(n: int, t: float) -> str:
        every = f", rounds {' / '.join(f'{x:.2f}' for x in rounds.get(n, []))} s" \
            if len(rounds.get(n, [])) > 1 else ""
        sent = f", {batches[n]} batches" if n in batches else ""
        return f"{n} worker{'s' if n > 1 else ''} {t:.2f} s (speed-up {base / t:.2f}{sent}{every})"

    start = {int(n): t for n, t in s.get("start", {}).items()}
    tail = f"; cluster start {', '.join(f'{start[n]:.1f} s' for n in sorted(start))}" if start else ""
    runs = f"{s['runs']} runs" + (f" of {s['stop_time']:g} s" if "stop_time" in s else "")
    load = s.get("load", "") + (f"; after: {s['load_after']}" if s.get("load_after") else "")
    return [f"Parameter study on Dask ({K.STUDY}), {runs}, the shortest of the rounds: "
            + ", ".join(one(n, t) for n, t in sorted(w.items())) + tail + f" ({load})"]


def header(rep: Report) -> str:
    return "\n".join(f"- {k}: {v}" for k, v in rep.info.items())
