"""Memory per instantiate/free cycle of an FMU in one process (run in a subprocess by the tests).

usage: python cycles.py <FMU> <cycles> [step]   ("step": also initialize and do one step per cycle)
Prints "PER_CYCLE_BYTES <b>" (tracemalloc: Python allocations still alive, after a warm-up, per
cycle) and "PER_CYCLE_OBJECTS <n>" (objects tracked by the garbage collector, per cycle).
"""

import gc
import sys
import tracemalloc

from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave


def cycle(s: FMU2Slave, step: bool) -> None:
    s.instantiate()
    if step:
        s.setupExperiment(startTime=0.0)
        s.enterInitializationMode()
        s.exitInitializationMode()
        s.doStep(0.0, 0.001)
        s.terminate()
    s.freeInstance()


def main() -> None:
    fmu, n = sys.argv[1], int(sys.argv[2])
    step = len(sys.argv) > 3 and sys.argv[3] == "step"
    md = read_model_description(fmu)
    s = FMU2Slave(guid=md.guid, unzipDirectory=extract(fmu), modelIdentifier=md.coSimulation.modelIdentifier,
                  instanceName="cycle")
    for _ in range(20):  # warm-up: imports, caches, the pooled component
        cycle(s, step)
    gc.collect()
    tracemalloc.start()
    objects0 = len(gc.get_objects())
    size0 = tracemalloc.get_traced_memory()[0]
    for _ in range(n):
        cycle(s, step)
    gc.collect()
    size1 = tracemalloc.get_traced_memory()[0]
    objects1 = len(gc.get_objects())
    print(f"PER_CYCLE_BYTES {(size1 - size0) / n:.1f}")
    print(f"PER_CYCLE_OBJECTS {(objects1 - objects0) / n:.3f}")


if __name__ == "__main__":
    main()
