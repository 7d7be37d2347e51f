"""Load a plain pythonfmu FMU (the bench's Floor.fmu, no railcart wrapper) through the bench's
RawSlave, step it, free it and exit: run by tests/test_bench.py under valgrind, where an exit that
writes into freed memory (issue 20, item 8) shows as an invalid access.

usage: python floor_exit.py FOLDER  (Floor.fmu is built there)
"""

import sys
from pathlib import Path

from pythonfmu import FmuBuilder

from railcart.bench.harness import RawSlave, floor_script

folder = Path(sys.argv[1])
fmu = Path(FmuBuilder.build_FMU(floor_script(folder), dest=folder))
x = RawSlave(fmu, tolerance=None)
for i in range(10):
    x.s.setReal([x.vr["u"]], [1.0])
    x.s.doStep(i * 1e-3, 1e-3)
x.close()
print("FLOOR_DONE")
