"""railcart bench: the benchmarks (railcart.bench; options of its own: railcart bench --help)."""

NAME = "bench"
OWN_ARGUMENTS = True


def add(sub) -> None:
    sub.add_parser(NAME, help="benchmarks: floor, RailCart.fmu, co-simulation, baseline "
                              "(benchmarks/RESULTS.md); railcart bench --help")


def run_argv(argv: list[str]) -> int:
    """bench.main(argv), its errors as one line (railcart bench has no --debug: its own parser)."""
    import argparse

    from railcart import bench

    from .common import run_command

    return run_command(NAME, lambda _: bench.main(argv), argparse.Namespace())
