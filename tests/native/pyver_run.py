"""Both FMUs in whatever Python runs this (tests/test_pyver.py runs it under each CPython minor).

usage: <python> tests/native/pyver_run.py FMU_DIR OUT.json

Needs fmpy and numpy (scipy for the Radau case, which is left out without it). Writes OUT.json:
the interpreter, the libpython mapped into the process, every message of warning and worse, and
the outputs after each case as hexadecimal floats (bit for bit comparable), with the inputs of
``CASES``. RAILCART_HOT_PATH in the environment selects the FMUs' path as usual.
"""
import json
import sys
from ctypes import byref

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

#: name: (FMU, Real inputs and parameters, Integer inputs and parameters, steps, step size)
CASES = {
    "cart": ("RailCart", {"M1": 1400.0, "M2": 10006.2}, {}, 300, 0.01),
    "cart_radau": ("RailCart", {"M1": 1400.0, "M2": 10006.2}, {"solver": 1}, 40, 0.01),
    "motor": ("MotorCharacteristic", {"w": 1.5}, {"direction": 1}, 100, 0.01),
}
STATE_AT = 150  # cart: the state saved (serialized) after this step, the rest done twice

messages = []


def _logger(env, name, status, category, message):
    if status >= 1:  # fmi2Warning and worse
        messages.append(message.decode("utf-8", "replace"))


# one set of callbacks for every instance, alive until the end (fmpy's logger proxy keeps a pointer)
LOGGER = fmi2CallbackLoggerTYPE(_logger)
CALLBACKS = fmi2CallbackFunctions()
CALLBACKS.logger = LOGGER
CALLBACKS.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
CALLBACKS.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
addLoggerProxy(byref(CALLBACKS))


def run(folder, name):
    model, reals, ints, steps, h = CASES[name]
    md = read_model_description(f"{folder}/{model}.fmu")
    vr = {v.name: v.valueReference for v in md.modelVariables}
    outputs = [v.name for v in md.modelVariables if v.causality == "output" and v.type == "Real"]
    s = FMU2Slave(guid=md.guid, unzipDirectory=extract(f"{folder}/{model}.fmu"),
                  modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
    s.instantiate(callbacks=CALLBACKS)
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    for k, x in ints.items():
        s.setInteger([vr[k]], [x])
    for k, x in reals.items():
        s.setReal([vr[k]], [x])
    s.exitInitializationMode()
    out = {}
    t = 0.0  # the communication points as tests/native/host.c makes them: t += h
    for i in range(steps):
        s.doStep(t, h)
        t += h
        if name == "cart" and i + 1 == STATE_AT:
            saved, t_saved = s.serializeFMUstate(s.getFMUstate()), t
    values = s.getReal([vr[n] for n in outputs])
    out["values"] = dict(zip(outputs, [float(x).hex() for x in values]))
    if name == "cart":  # the state restored from its bytes: the same steps give the same values
        s.setFMUstate(s.deSerializeFMUstate(saved))
        t = t_saved
        for _ in range(STATE_AT, steps):
            s.doStep(t, h)
            t += h
        again = s.getReal([vr[n] for n in outputs])
        out["state_restored_equal"] = [float(x).hex() for x in again] == [float(x).hex() for x in values]
    s.terminate()
    s.freeInstance()
    return out


def main(folder, target):
    try:
        import scipy  # noqa: F401

        names = list(CASES)
    except ImportError:
        names = [n for n in CASES if n != "cart_radau"]
    result = {"version": sys.version.split()[0], "executable": sys.executable,
              "cases": {name: run(folder, name) for name in names}}
    with open("/proc/self/maps") as maps:
        result["libpython"] = sorted({line.split()[-1] for line in maps if "libpython" in line})
    result["messages"] = messages
    with open(target, "w") as f:
        json.dump(result, f, indent=1)


if __name__ == "__main__":
    main(*sys.argv[1:3])
