"""Sweep MotorCharacteristic.fmu's input w over its range and beyond (run in a subprocess).

usage: python sweep_motor.py <FMU> <out.json> <cases.json>
cases.json: [{"name": ..., "start": {parameter: value}, "inside": [w, ...], "outside": [w, ...]}].
For each case, an instance with those parameters; every w of "inside" with direction +1, -1 and
0 through raw FMI calls (fmi2SetReal, fmi2SetInteger, fmi2DoStep, fmi2GetReal): the statuses and
the outputs after the set and after the step; "python_calls": the FMU's own Python functions
entered during those calls (0 on the native hot path). Then every w of "outside" on a fresh
(reset) instance: the statuses, the outputs after the set and after the failed step, and the
messages logged.
"""

import ctypes
import gc
import json
import math
import sys
from ctypes import byref
from pathlib import Path

from fmpy import extract, read_model_description
from fmpy.fmi2 import (
    FMU2Slave,
    calloc,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
    free,
)
from fmpy.logging import addLoggerProxy

D, U = ctypes.c_double, ctypes.c_uint
OUTPUTS = ("M", "M_motor", "n_motor", "slip", "P")


def _json_float(x: float):
    return x if math.isfinite(x) else repr(x)  # JSON has no nan/inf: their repr


def main() -> None:
    fmu, out, cases = sys.argv[1], sys.argv[2], json.loads(Path(sys.argv[3]).read_text())
    md = read_model_description(fmu)
    folder = extract(fmu)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    types = {v.name: v.type for v in md.modelVariables}
    messages: list[str] = []

    def logger(env, name, status, category, message):
        messages.append(message.decode())

    callbacks = fmi2CallbackFunctions()
    log_fn = fmi2CallbackLoggerTYPE(logger)
    callbacks.logger = log_fn
    callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
    callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
    addLoggerProxy(byref(callbacks))
    s = FMU2Slave(guid=md.guid, unzipDirectory=folder, modelIdentifier=md.coSimulation.modelIdentifier,
                  instanceName="sweep")
    s.instantiate(callbacks=callbacks, loggingOn=True)
    dll, c = s.dll, s.component
    wvr, wv = (U * 1)(vr["w"]), (D * 1)()
    dvr, dv = (U * 1)(vr["direction"]), (ctypes.c_int * 1)()
    ovr, ov = (U * len(OUTPUTS))(*(vr[n] for n in OUTPUTS)), (D * len(OUTPUTS))()
    here = str(Path(folder).resolve())
    calls = 0

    def count(frame, event, arg):
        nonlocal calls
        if event == "call" and frame.f_code.co_filename.startswith(here):
            calls += 1

    def initialize(start: dict) -> None:
        s.setupExperiment(startTime=0.0)
        s.enterInitializationMode()
        for k, v in start.items():
            if types[k] == "String":
                s.setString([vr[k]], [v])
            elif types[k] == "Integer":
                s.setInteger([vr[k]], [int(v)])
            else:
                s.setReal([vr[k]], [float(v)])
        s.exitInitializationMode()

    def outputs() -> list:
        st = dll.fmi2GetReal(c, ovr, len(OUTPUTS), ov)
        return [st, *map(_json_float, ov[:])]

    result = []
    for case in cases:
        s.reset()
        initialize(case["start"])
        rows = []
        wv[0] = 0.0  # one call first: after a reset the wrapper takes the plan's address from Python
        dll.fmi2SetReal(c, wvr, 1, wv)
        dll.fmi2DoStep(c, D(0.0), D(1e-3), 1)
        gc.collect()  # the finalizers of the instances before the reset run now, not inside the count
        gc.disable()
        calls = 0
        sys.setprofile(count)
        t = 1e-3
        for d in (1, -1, 0):
            dv[0] = d
            set_d = dll.fmi2SetInteger(c, dvr, 1, dv)
            for w in case["inside"]:
                wv[0] = w
                set_w = dll.fmi2SetReal(c, wvr, 1, wv)
                after_set = outputs()
                step = dll.fmi2DoStep(c, D(t), D(1e-3), 1)
                t += 1e-3
                rows.append([d, w, set_d, set_w, after_set, step, outputs()])
        sys.setprofile(None)
        gc.enable()
        outside = []
        for w in case["outside"]:
            s.reset()
            initialize(case["start"])
            wv[0] = 1.0
            dll.fmi2SetReal(c, wvr, 1, wv)
            before = outputs()
            del messages[:]
            wv[0] = w
            set_w = dll.fmi2SetReal(c, wvr, 1, wv)
            after_set = outputs()
            step = dll.fmi2DoStep(c, D(0.0), D(1e-3), 1)
            outside.append({"w": _json_float(w), "before": before, "set": set_w, "after_set": after_set,
                            "step": step, "after_step": outputs(), "messages": list(messages)})
        result.append({"name": case["name"], "rows": [[d, _json_float(w), sd, sw, a, st, b]
                                                      for d, w, sd, sw, a, st, b in rows],
                       "python_calls": calls, "outside": outside})
    Path(out).write_text(json.dumps(result))
    s.freeInstance()  # after the last failed step: no fmi2Terminate


if __name__ == "__main__":
    main()
