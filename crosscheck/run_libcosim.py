"""Run an FMU or a system in libcosim (PyPI's libcosimpy) and write the result as a CSV.

libcosimpy has no command line of its own; this is the one the cross-check uses
(tests/test_hosts.py runs it in a subprocess: a Python exception inside an FMU makes
libcosim report a fatal error and then crash the whole process). Usage, from the
repository root after ``railcart build``:

    # the cart with both motors (OspSystemStructure.xml, or an SSP archive) and a schedule
    python crosscheck/run_libcosim.py system crosscheck/RailCartSystem/OspSystemStructure.xml \
        --scenario crosscheck/RailCartSystem/libcosim_scenario.json --stop-time 2.5 --every 10 \
        --output RailCartSystem_libcosim.csv
    python crosscheck/run_libcosim.py system build/RailCartSystem.ssp --step 0.001 ...

    # one FMU with the cross-check input file and options (start, stop, step, tolerance)
    python crosscheck/run_libcosim.py fmu build/RailCart.fmu --input crosscheck/RailCart/RailCart_in.csv \
        --options crosscheck/RailCart/RailCart_ref.opt --set default_tolerance=1e-9 \
        --output RailCart_libcosim.csv

Columns: ``time`` and, per simulator, every input and output (``instance.variable`` for a
system, ``variable`` for one FMU). Rows: after every ``--every``-th communication step
(libcosim initializes with the first step, so there is no row at the start time).

Inputs from an input file are applied as fmpy applies them (``fmpy.simulate_fmu``): at
each communication point t_k the value interpolated at t_k (the value after a
discontinuity), held over the step, through libcosim's override manipulator. libcosim
does not pass a tolerance to fmi2SetupExperiment: give the FMU's tolerance parameter
(``--set default_tolerance=<RelTol>`` for the project's RailCart.fmu).
"""

from __future__ import annotations

import argparse
import csv
import sys
import time
from pathlib import Path

NS = 1_000_000_000  # libcosim times are integer nanoseconds


def _libcosim():
    try:
        from libcosimpy.CosimEnums import CosimVariableCausality, CosimVariableType
        from libcosimpy.CosimExecution import CosimExecution
        from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
        from libcosimpy.CosimManipulator import CosimManipulator
        from libcosimpy.CosimObserver import CosimObserver
        from libcosimpy.CosimSlave import CosimLocalSlave
    except ImportError as exc:
        sys.exit(f"libcosimpy is not installed ({exc}): pip install libcosimpy")
    return (CosimExecution, CosimObserver, CosimManipulator, CosimLocalSlave, CosimVariableType,
            CosimVariableCausality, log_output_level, CosimLogLevel)


def ns(seconds: float) -> int:
    return int(round(seconds * NS))


class Recorder:
    """Reads inputs and outputs of every simulator through a last-value observer."""

    def __init__(self, execution, observer, types, causalities, prefix: bool):
        self.observer = observer
        self.columns: list[str] = []
        self.plan = []  # (slave index, getter, [vr], first column)
        getters = {types.REAL: observer.last_real_values, types.INTEGER: observer.last_integer_values,
                   types.BOOLEAN: observer.last_boolean_values}
        wanted = (causalities.INPUT.value, causalities.OUTPUT.value)
        for info in sorted(execution.slave_infos(), key=lambda i: i.index):
            name = info.name.decode()
            by_type: dict = {}
            for v in execution.slave_variables(info.index):
                typ = types(v.type)
                if v.causality in wanted and typ in getters:
                    by_type.setdefault(typ, []).append((v.name.decode(), v.reference))
            for typ, items in by_type.items():
                self.plan.append((info.index, getters[typ], [r for _, r in items], len(self.columns)))
                self.columns += [f"{name}.{n}" if prefix else n for n, _ in items]

    def row(self) -> list:
        out = [0.0] * len(self.columns)
        for index, get, vrs, first in self.plan:
            for k, x in enumerate(get(index, vrs)):
                out[first + k] = x
        return out


def write_csv(path: Path, columns: list[str], rows: list[tuple[float, list]]) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("w", newline="") as f:
        w = csv.writer(f, quoting=csv.QUOTE_NONE, escapechar="\\")
        f.write(",".join(f'"{c}"' for c in ["time", *columns]) + "\n")
        for t, values in rows:
            w.writerow([repr(t)] + [repr(float(x)) if isinstance(x, float) else str(int(x)) for x in values])


def run(execution, recorder, steps: int, every: int, step_ns: int, before_step=None) -> list:
    from libcosimpy._internal import get_last_error_message

    rows = []
    for k in range(steps):
        if before_step is not None:
            before_step(k)
        if not execution.step():
            sys.exit(f"libcosim: step {k + 1} (t = {k * step_ns / NS:g} s) failed: "
                     f"{get_last_error_message()}")
        if (k + 1) % every == 0 or k + 1 == steps:
            rows.append((execution.status().current_time / NS, recorder.row()))
    return rows


def system(args) -> None:
    (Execution, Observer, Manipulator, _, types, causalities, log_level, levels) = _libcosim()
    log_level(levels.WARNING)
    path = Path(args.path)
    if not path.exists():
        sys.exit(f"{path}: no such file")
    if path.suffix == ".ssp" or path.is_dir():
        execution = Execution.from_ssp_file(str(path.resolve()), ns(args.step) if args.step else None)
    else:
        execution = Execution.from_osp_config_file(str(path.resolve()))
    index = {i.name.decode(): i.index for i in execution.slave_infos()}
    refs = {n: {v.name.decode(): (v.reference, types(v.type)) for v in execution.slave_variables(i)}
            for n, i in index.items()}
    from railcart.cosim.scenarios.address import parse_value

    for item in args.set or []:
        key, _, text = item.partition("=")
        inst, _, var = key.partition(".")
        if inst not in refs or var not in refs[inst]:
            sys.exit(f"--set {item}: no variable {var!r} in simulator {inst!r}")
        _initial(execution, index[inst], *refs[inst][var], parse_value(text), types)
    observer = Observer.create_last_value()
    execution.add_observer(observer)
    if args.scenario:
        manipulator = Manipulator.create_scenario_manager()
        execution.add_manipulator(manipulator)
        if not execution.load_scenario(manipulator, str(Path(args.scenario).resolve())):
            from libcosimpy._internal import get_last_error_message

            sys.exit(f"libcosim: scenario {args.scenario} not loaded: {get_last_error_message()}")
    step = args.step or _osp_step(path)
    step_ns = ns(step)
    steps = int(round(args.stop_time / step))
    rec = Recorder(execution, observer, types, causalities, prefix=True)
    started = time.perf_counter()
    rows = run(execution, rec, steps, args.every, step_ns)
    write_csv(Path(args.output), rec.columns, rows)
    print(f"libcosim: {len(index)} simulators, {steps} steps of {step:g} s to t = {rows[-1][0]:g} s in "
          f"{time.perf_counter() - started:.1f} s; wrote {args.output}")


def _osp_step(path: Path) -> float:
    """BaseStepSize of an OspSystemStructure.xml, or baseStepSize of an SSD's OSP annotation."""
    import zipfile
    from xml.etree import ElementTree as ET

    if path.suffix == ".ssp":
        with zipfile.ZipFile(path) as z:
            root = ET.fromstring(z.read("SystemStructure.ssd"))
    elif path.is_dir():
        root = ET.parse(path / "SystemStructure.ssd").getroot()
    else:
        root = ET.parse(path).getroot()
    for el in root.iter():
        if el.tag.endswith("BaseStepSize") and el.text:
            return float(el.text)
        if el.tag.endswith("FixedStepAlgorithm") and el.get("baseStepSize"):
            return float(el.get("baseStepSize"))
    sys.exit(f"{path}: give --step (no base step size found)")


def _initial(execution, slave, vr, typ, value, types) -> None:
    if typ == types.REAL:
        ok = execution.real_initial_value(slave, vr, float(value))
    elif typ == types.INTEGER:
        ok = execution.integer_initial_value(slave, vr, int(value))
    elif typ == types.BOOLEAN:
        ok = execution.boolean_initial_value(slave, vr, bool(value))
    else:
        ok = execution.string_initial_value(slave, vr, str(value))
    if not ok:
        sys.exit(f"libcosim: initial value {value!r} for vr {vr} of slave {slave} refused")


def fmu(args) -> None:
    import host_files
    from fmpy import read_model_description
    from fmpy.util import read_ref_opt_file

    from railcart.cosim.scenarios.address import parse_value

    (Execution, Observer, Manipulator, LocalSlave, types, causalities, log_level, levels) = _libcosim()
    log_level(levels.WARNING)
    opt = read_ref_opt_file(args.options) if args.options else {}
    start = float(opt.get("StartTime", 0.0))
    stop = float(args.stop_time or opt["StopTime"])
    step = float(args.step or opt["StepSize"])
    md = read_model_description(args.path)
    by_name = {v.name: v for v in md.modelVariables}
    execution = Execution.from_step_size(ns(step))
    slave = execution.add_local_slave(LocalSlave(str(Path(args.path).resolve()), args.instance))
    if slave < 0:
        from libcosimpy._internal import get_last_error_message

        sys.exit(f"libcosim: {args.path} not loaded: {get_last_error_message()}")
    tmap = {"Real": types.REAL, "Integer": types.INTEGER, "Boolean": types.BOOLEAN, "String": types.STRING}
    initial, actions = ({}, [])
    if args.input:
        initial, actions = host_files.input_actions(args.path, args.input, start, stop, step, args.instance)
    for item in args.set or []:
        name, _, text = item.partition("=")
        initial[name] = parse_value(text)
    for name, value in initial.items():
        if name not in by_name:
            sys.exit(f"{args.path} has no variable {name!r}")
        v = by_name[name]
        _initial(execution, slave, v.valueReference, tmap[v.type], value, types)
    manipulator = Manipulator.create_override()
    execution.add_manipulator(manipulator)
    setters = {"Real": manipulator.slave_real_values, "Integer": manipulator.slave_integer_values}
    pending = list(reversed(actions))

    def before_step(k: int) -> None:
        t = start + k * step  # the communication point, as host_files.input_actions computes it
        while pending and pending[-1].time <= t + 1e-9 * step:
            a = pending.pop()
            if not setters[a.type](slave, [by_name[a.variable].valueReference], [a.value]):
                sys.exit(f"libcosim: override of {a.variable} at t = {t:g} s refused")

    observer = Observer.create_last_value()
    execution.add_observer(observer)
    rec = Recorder(execution, observer, types, causalities, prefix=False)
    steps = int(round((stop - start) / step))
    started = time.perf_counter()
    rows = run(execution, rec, steps, 1, ns(step), before_step)
    rows = [(start + t, values) for t, values in rows]
    write_csv(Path(args.output), rec.columns, rows)
    print(f"libcosim: {md.modelName}, {steps} steps of {step:g} s to t = {rows[-1][0]:g} s in "
          f"{time.perf_counter() - started:.1f} s; wrote {args.output}")


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sub = ap.add_subparsers(dest="mode", required=True)
    s = sub.add_parser("system", help="an OspSystemStructure.xml or an SSP (archive or folder)")
    s.add_argument("path")
    s.add_argument("--stop-time", type=float, required=True)
    s.add_argument("--step", type=float, help="communication step (s); default: the OSP BaseStepSize")
    s.add_argument("--scenario", help="libcosim scenario file (JSON/YAML)")
    s.add_argument("--every", type=int, default=1, help="record every N-th step")
    s.add_argument("--set", action="append", metavar="INSTANCE.VAR=VALUE", help="initial value")
    s.add_argument("--output", required=True)
    s.set_defaults(func=system)
    f = sub.add_parser("fmu", help="one FMU with an input file (FMI cross-check rules)")
    f.add_argument("path")
    f.add_argument("--input", help="input CSV (time first, then input variables)")
    f.add_argument("--options", help="<model>_ref.opt (StartTime, StopTime, StepSize, RelTol)")
    f.add_argument("--stop-time", type=float)
    f.add_argument("--step", type=float)
    f.add_argument("--instance", default="instance")
    f.add_argument("--set", action="append", metavar="VAR=VALUE", help="initial value (e.g. a parameter)")
    f.add_argument("--output", required=True)
    f.set_defaults(func=fmu)
    args = ap.parse_args(argv)
    args.func(args)


if __name__ == "__main__":
    main()
