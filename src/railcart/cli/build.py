"""railcart build: both FMUs and the SSP archive (railcart.fmi.builder.build_all)."""

NAME = "build"


def add(sub) -> None:
    b = sub.add_parser(NAME, help="build RailCart.fmu, MotorCharacteristic.fmu and RailCartSystem.ssp")
    b.add_argument("--dest", help="folder (default: build/ of the checkout, else ./build)")
    b.add_argument("--no-register", action="store_true",
                   help="do not record this Python as the runtime of railcart FMUs in native hosts")


def run(args) -> int:
    from pathlib import Path

    from railcart.fmi import builder

    builder.build_all(Path(args.dest) if args.dest else None, register=not args.no_register)
    return 0
