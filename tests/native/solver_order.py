"""Two runs of RailCart.fmu in one fresh process through fmpy.simulate_fmu (which extracts each
run into a folder of its own and deletes it after): solver 1 first, then solver 0, then the motor.
A later run must not need the first run's folder (the FMU's modules are shared by the runs).

usage: python solver_order.py FMU_DIR
"""

import sys
from pathlib import Path

from fmpy import simulate_fmu

folder = Path(sys.argv[1])
for solver in (1, 0):
    r = simulate_fmu(str(folder / "RailCart.fmu"), stop_time=0.05, output_interval=0.01,
                     start_values={"solver": solver})
    print(f"SOLVER_{solver}_ROWS {len(r)}")
for _ in range(2):
    r = simulate_fmu(str(folder / "MotorCharacteristic.fmu"), stop_time=0.1, output_interval=0.05)
    print(f"MOTOR_ROWS {len(r)}")
