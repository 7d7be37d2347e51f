"""railcart simulate: one scenario file through the co-simulation master
(railcart.cosim.presentation.jobs.simulate)."""

from .common import (
    TIMEOUT_STATUS,
    CommandFailed,
    fmu_dir_option,
    overwrite_option,
    positive,
    run_options,
    step_option,
)

NAME = "simulate"

SET_HELP = """change a parameter or start value for this run (repeatable), named as in the scenario
files: a cart parameter (m2=5000, cart.L=9), a motor parameter (travel.lambda_k=2.2,
hoist.M_start=150; travel.preset=NAME, travel.torque=N.m), a start value ('q[6]=0.05'), a run
setting (simulation.tolerance=1e-8), a schedule entry's value ('schedule.travel stop.travel_brake=2500');
a value may carry a unit, converted to the declared one (m2=5t, cart.L=600cm, travel.n_0=1500rpm);
checked like a scenario file before anything runs"""


def add(sub) -> None:
    s = sub.add_parser(NAME, help="run a scenario file through the co-simulation master")
    s.add_argument("scenario", help="scenario file, or the name of one in examples/scenarios/; or an SSP "
                   "(build/RailCartSystem.ssp, an unpacked SSP folder, an .ssd): the system it describes "
                   "with its own FMUs, parameter sets and DefaultExperiment; or an .ssv parameter set (names "
                   "cart.m2, travel.lambda_k) on the build's RailCartSystem.ssp")
    s.add_argument("--set", dest="settings", action="append", default=[], metavar="NAME=VALUE",
                   help=" ".join(SET_HELP.split()))
    step_option(s, "communication step in s (default: the scenario's, else %(default_step)s)")
    s.add_argument("--algorithm", choices=("gauss-seidel", "jacobi"),
                   help="coupling order (default: the scenario's, else gauss-seidel)")
    s.add_argument("--stop-time", type=positive, help="end time in s (default: the scenario's)")
    s.add_argument("--output", "-o", action="append", metavar="FILE",
                   help="result file, .csv, .mat (the Modelica/Dymola result layout: DyMat, OMPython, "
                        "OMEdit, Dymola) or .parquet; repeatable, each in the format of its extension "
                        "(-o r.csv -o r.mat); default: out/<scenario name>.csv, or the extension of --format")
    s.add_argument("--format", choices=("csv", "mat", "matlab", "parquet"),
                   help="format of the result file, which must agree with its extension (default: from the "
                        "extension); matlab: a .mat of one column vector per signal (MATLAB 5)")
    s.add_argument("--csv-units", action="store_true",
                   help="CSV titles of name [unit] (q[4] [m]) instead of the plain names (a CSV "
                        "fmpy simulate --input-file and other tools read)")
    s.add_argument("--outputs", action="append", metavar="NAMES",
                   help="record only these signals: names or globs, comma separated, repeatable "
                        "(v_cart,swing_deg; 'q[*]'; 'travel.*'); time is always recorded")
    s.add_argument("--output-interval", type=positive, metavar="S",
                   help="record a row every S seconds, a multiple of the step (default: the scenario's, "
                        "else every step)")
    s.add_argument("--summary", metavar="FILE.json", help="also write the run's summary as JSON")
    s.add_argument("--plot", help="also write an overview PNG to this file")
    overwrite_option(s)
    fmu_dir_option(s, built=False)
    s.add_argument("--fmus", choices=("pythonfmu", "standalone"),
                   help="which build of the FMUs: the pythonfmu FMUs (default; all solvers) or the "
                        "standalone FMUs in C (<fmu dir>/standalone/: no Python, solver 0); an SSP runs "
                        "its own FMUs")
    run_options(s)


def run(args) -> int:
    from railcart.cosim.presentation import jobs

    job = jobs.simulate(args.scenario, step=args.step, algorithm=args.algorithm, stop_time=args.stop_time,
                        output=args.output, plot=args.plot, fmu_dir=args.fmu_dir, settings=args.settings,
                        outputs=args.outputs, output_interval=args.output_interval, format=args.format,
                        summary=args.summary, overwrite=args.overwrite, fmus=args.fmus,
                        csv_units=args.csv_units, timeout=args.timeout, progress=args.progress,
                        fmi_logging=args.fmi_logging, fmi_log=args.fmi_log)
    if not job.ok:  # the FMU's message, on stderr (the files written are named in it)
        raise CommandFailed("; ".join(job.errors) or "the run failed", TIMEOUT_STATUS if job.timed_out else 1)
    return 0
