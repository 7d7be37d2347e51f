"""The in-process hosts of `railcart bench` in one process, then exit (issue 20, item 8): a plain
pythonfmu FMU (Floor.fmu) and RailCart.fmu through fmpy, RailCart.fmu through ctypes, the system in
libcosim, a Dask LocalCluster with one worker; run many times by tests/test_bench.py with glibc's
heap checks on (MALLOC_CHECK_=3, MALLOC_PERTURB_): an exit that corrupts the heap aborts.

usage: python bench_hosts_exit.py FMU_DIR WORK  (FMU_DIR: RailCart.fmu, MotorCharacteristic.fmu;
Floor.fmu is built into WORK once and reused)
"""

import sys
from pathlib import Path

fmu_dir, work = Path(sys.argv[1]), Path(sys.argv[2])


def floor_fmu() -> Path:
    fmu = work / "Floor.fmu"
    if not fmu.is_file():
        from pythonfmu import FmuBuilder

        from railcart.bench.harness import floor_script

        (work / "floor").mkdir(parents=True, exist_ok=True)
        FmuBuilder.build_FMU(floor_script(work / "floor"), dest=work)
    return fmu


def main() -> None:
    from railcart.bench.harness import CtypesSlave, RawSlave

    for fmu in (floor_fmu(), fmu_dir / "RailCart.fmu"):  # fmpy's FMU2Slave
        x = RawSlave(fmu, tolerance=None)
        for i in range(20):
            x.s.doStep(i * 1e-3, 1e-3)
        x.close()
    c = CtypesSlave(fmu_dir / "RailCart.fmu")  # raw ctypes calls, as the master's stream
    step = c.inst.stepper()
    for i in range(20):
        step(i * 1e-3, 1e-3)
    c.close()

    from railcart.bench import hosts  # libcosim in this process (libcosimpy loads the FMUs itself)

    if hosts.libcosim_available() is None:
        from libcosimpy.CosimExecution import CosimExecution
        from libcosimpy.CosimLogging import CosimLogLevel, log_output_level

        log_output_level(CosimLogLevel.WARNING)
        osp = hosts.paper_case_osp(fmu_dir, work / "osp", 1e-3)
        ex = CosimExecution.from_osp_config_file(str(osp))
        ex.simulate_until(int(0.05 * 1e9))
        del ex

    from dask.distributed import Client, LocalCluster

    with LocalCluster(n_workers=1, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        with Client(cluster) as client:
            assert client.submit(sum, [1, 2, 3]).result() == 6
    print("HOSTS_DONE", flush=True)


if __name__ == "__main__":
    main()
