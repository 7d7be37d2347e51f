"""railcart build: both FMUs and the SSP archive (railcart.fmi.builder.build_all)."""

NAME = "build"


def add(sub) -> None:
    b = sub.add_parser(NAME, help="build RailCart.fmu, MotorCharacteristic.fmu and RailCartSystem.ssp")
    b.add_argument("--dest", help="folder (default: build/ of the checkout, else ./build)")
    b.add_argument("--register", action="store_true",
                   help="also record this Python as the one railcart FMUs use in native hosts (as "
                        "railcart register-python does; by default nothing outside --dest is written)")


def run(args) -> int:
    from pathlib import Path

    from railcart.fmi import builder

    builder.build_all(Path(args.dest) if args.dest else None)
    if args.register:
        from railcart.runtime import register_python

        print(register_python.message(*register_python.register()))
    return 0
