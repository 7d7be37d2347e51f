"""fmpy in whatever interpreter runs this: the FMU cases (API) and the cart system (SSP runner).

usage: <python> crosscheck/run_fmpy.py job.json

job.json (written by tests/test_hosts.py): the output folder, the cross-check cases (FMU, input
file, start, stop, step, tolerance, columns) and the SSP archive with its parameter set. Writes
<case>.csv, RailCartSystem_fmpy_ssp.csv and process.json (which interpreter and libpython ran
it). Needs only fmpy and numpy: tests/test_hosts.py runs it under Debian's own python3.11 too.
"""
import json
import sys
from pathlib import Path

import numpy as np
from fmpy import simulate_fmu
from fmpy.ssp.simulation import simulate_ssp
from fmpy.ssp.ssd import Parameter, ParameterSet
from fmpy.util import read_csv, write_csv

job = json.loads(Path(sys.argv[1]).read_text())
out = Path(job["out"])
for case in job["cases"]:
    res = simulate_fmu(case["fmu"], start_time=case["start"], stop_time=case["stop"],
                       output_interval=case["step"], relative_tolerance=case["reltol"],
                       input=read_csv(case["input"]), output=case["columns"])
    write_csv(str(out / (case["name"] + ".csv")), res)
ps = ParameterSet(name="defaults")
ps.parameters = [Parameter(name=n, type=t, value=v) for n, t, v in job["ssp"]["parameters"]]
res = simulate_ssp(job["ssp"]["path"], stop_time=job["ssp"]["stop"], step_size=job["ssp"]["step"],
                   parameter_set=ps)
cols = [n for n in res.dtype.names]
arr = np.zeros(len(res), dtype=[(n, "f8") for n in cols])
for n in cols:
    arr[n] = res[n]
write_csv(str(out / "RailCartSystem_fmpy_ssp.csv"), arr)
maps = sorted({line.split()[-1] for line in open("/proc/self/maps") if "libpython" in line})
(out / "process.json").write_text(json.dumps({"executable": sys.executable,
                                              "version": sys.version, "libpython": maps}))
print("done", sys.executable)
