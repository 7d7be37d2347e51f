"""Drive an FMU through raw FMI calls with a deterministic input sequence (run in a subprocess).

usage: python drive_fmu.py <FMU> <out.npy> <steps> <h> [profile]
RailCart: M1, M2, M1st, M2st change over the run (start, lift, brake); MotorCharacteristic: w sweeps
both ways, direction +1 / -1 / 0. Every output (Real and Boolean) is read after every step; the
array (steps x outputs) goes to out.npy. "profile": also prints "PYTHON_CALLS <n>", the Python
functions of the FMU's own code entered while the host loop ran (0 on the native hot path).
"""

import ctypes
import math
import sys
from pathlib import Path

import numpy as np
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

D, U = ctypes.c_double, ctypes.c_uint


def main() -> None:
    fmu, out, n, h = sys.argv[1], sys.argv[2], int(sys.argv[3]), float(sys.argv[4])
    profile = len(sys.argv) > 5 and sys.argv[5] == "profile"
    md = read_model_description(fmu)
    folder = extract(fmu)
    s = FMU2Slave(guid=md.guid, unzipDirectory=folder, modelIdentifier=md.coSimulation.modelIdentifier,
                  instanceName="drive")
    s.instantiate()
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    s.exitInitializationMode()
    vr = {v.name: v.valueReference for v in md.modelVariables}
    reals = [v.valueReference for v in md.modelVariables if v.causality == "output" and v.type == "Real"]
    bools = [v.valueReference for v in md.modelVariables if v.causality == "output" and v.type == "Boolean"]
    dll, c = s.dll, s.component
    rvr, rv = (U * len(reals))(*reals), (D * len(reals))()
    bvr, bv = (U * max(1, len(bools)))(*bools), (ctypes.c_int * max(1, len(bools)))()
    cart = "M1" in vr
    if cart:
        ivr, iv = (U * 4)(vr["M1"], vr["M2"], vr["M1st"], vr["M2st"]), (D * 4)()
    else:
        ivr, iv = (U * 1)(vr["w"]), (D * 1)()
        dvr, dv = (U * 1)(vr["direction"]), (ctypes.c_int * 1)()
    rows = np.empty((n, len(reals) + len(bools)))
    calls = 0
    here = str(Path(folder).resolve())

    def count(frame, event, arg):
        nonlocal calls
        if event == "call" and frame.f_code.co_filename.startswith(here):
            calls += 1

    if profile:
        sys.setprofile(count)
    for k in range(n):
        t = k * h
        if cart:
            iv[0] = 1500.0 * math.exp(-t) if t < 2.0 else 0.0
            iv[1] = 14000.0 if t < 1.0 else 9810.0
            iv[2] = 0.0 if t < 2.0 else 3000.0
            iv[3] = 0.0 if t < 1.5 else 20000.0
            assert dll.fmi2SetReal(c, ivr, 4, iv) == 0
        else:
            iv[0] = 40.0 * math.sin(3.0 * t)
            dv[0] = (1, -1, 0)[(k // 50) % 3]
            assert dll.fmi2SetReal(c, ivr, 1, iv) == 0
            assert dll.fmi2SetInteger(c, dvr, 1, dv) == 0
        assert dll.fmi2DoStep(c, D(t), D(h), 1) == 0, f"doStep at t = {t}"
        assert dll.fmi2GetReal(c, rvr, len(reals), rv) == 0
        rows[k, :len(reals)] = rv[:]
        if bools:
            assert dll.fmi2GetBoolean(c, bvr, len(bools), bv) == 0
            rows[k, len(reals):] = bv[:len(bools)]
    sys.setprofile(None)
    if profile:
        print("PYTHON_CALLS", calls)
    np.save(out, rows)
    s.terminate()
    s.freeInstance()


if __name__ == "__main__":
    main()
