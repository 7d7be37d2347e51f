"""railcart register-python: name the Python of railcart FMUs in native hosts
(railcart.runtime.register_python)."""

NAME = "register-python"


def add(sub) -> None:
    r = sub.add_parser(NAME, help="record a Python environment as the one railcart FMUs use in hosts "
                                  "without Python (ecos, C++ simulators): writes the runtime file")
    r.add_argument("--python", help="the environment's interpreter (CPython 3.10 or newer with numpy; "
                                    "default: the one running railcart)")


def run(args) -> int:
    import sys

    from railcart.runtime import register_python

    if args.python:
        status, out = register_python.register_with(args.python)
        print(out, file=sys.stdout if status == 0 else sys.stderr)
        return status
    try:
        print(register_python.message(*register_python.register()))
    except ValueError as exc:
        print(exc, file=sys.stderr)
        return 1
    return 0
