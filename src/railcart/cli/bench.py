"""railcart bench: the benchmarks (railcart.bench; options of its own: railcart bench --help)."""

NAME = "bench"
OWN_ARGUMENTS = True


def add(sub) -> None:
    sub.add_parser(NAME, help="benchmarks: floor, RailCart.fmu, co-simulation, baseline "
                              "(benchmarks/RESULTS.md); railcart bench --help")


def run_argv(argv: list[str]) -> int:
    from railcart import bench

    return bench.main(argv)
