"""One run of paper_start_lifting on the FMUs of a folder, its stepping loop timed (Result.loop):
what benchmarks/bench_no_compiler.py runs in a process with and without a C compiler on PATH.

Usage: python timed_run.py FMU_DIR STOP_TIME   (prints one JSON line: loop s, steps, elapsed s)
"""

import json
import sys

from railcart.cosim import load, run

res = run(load("paper_start_lifting"), stop_time=float(sys.argv[2]), fmu_dir=sys.argv[1], check=True,
          build=False)
print(json.dumps({"loop": res.loop[0], "steps": res.steps, "elapsed": res.elapsed}))
