"""Run in a subprocess by test_wrapper: a Probe instance hits fmi2Fatal, then every call is tried.

usage: python fatal_probe.py <Probe.fmu> <folder to extract into>
Prints "<call> <status>" lines, the log and ALIVE (a use of pythonfmu's dangling pointers would
crash before that).
"""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # tests/: the harness in conftest
from conftest import Fmu, Log, status_of  # noqa: E402

log = Log()
fmu = Fmu(Path(sys.argv[1]), Path(sys.argv[2]))
s = fmu.initialized(log)
state = s.getFMUstate()
s.setReal([fmu.vr["u"]], [2.0])
print("fatal", status_of(s.doStep, 0.0, 0.01))
for name, call, args in [("getReal", s.getReal, ([fmu.vr["y"]],)),
                         ("setReal", s.setReal, ([fmu.vr["u"]], [0.0])),
                         ("setFMUstate", s.setFMUstate, (state,)),
                         ("reset", s.reset, ()),
                         ("doStep", s.doStep, (0.0, 0.01))]:
    print(name, status_of(call, *args))
s.freeInstance()
print("LOG", log.text())
print("ALIVE")
