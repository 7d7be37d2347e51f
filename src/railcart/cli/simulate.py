"""railcart simulate: one scenario file through the co-simulation master (railcart.cosim.jobs.simulate)."""

from .common import fmu_dir_option, positive, step_option

NAME = "simulate"


def add(sub) -> None:
    s = sub.add_parser(NAME, help="run a scenario file through the co-simulation master")
    s.add_argument("scenario", help="scenario file, or the name of one in examples/scenarios/")
    step_option(s, "communication step in s (default: the scenario's, else %(default_step)s)")
    s.add_argument("--algorithm", choices=("gauss-seidel", "jacobi"),
                   help="coupling order (default: the scenario's, else gauss-seidel)")
    s.add_argument("--stop-time", type=positive, help="end time in s (default: the scenario's)")
    s.add_argument("--output", "-o", help="CSV file (default: out/<scenario name>.csv)")
    s.add_argument("--plot", help="also write an overview PNG to this file")
    fmu_dir_option(s, built=False)


def run(args) -> int:
    from railcart.cosim import jobs

    job = jobs.simulate(args.scenario, step=args.step, algorithm=args.algorithm, stop_time=args.stop_time,
                        output=args.output, plot=args.plot, fmu_dir=args.fmu_dir)
    return 0 if job.ok else 1
