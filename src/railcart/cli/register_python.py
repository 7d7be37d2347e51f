"""railcart register-python: name the Python of railcart FMUs in native hosts
(railcart.runtime.register_python)."""

NAME = "register-python"


def add(sub) -> None:
    r = sub.add_parser(NAME, help="record a Python environment as the one railcart FMUs use in hosts "
                                  "without Python (ecos, C++ simulators): writes the runtime file")
    r.add_argument("--python", help="the environment's interpreter (CPython 3.10 or newer with numpy; "
                                    "default: the one running railcart)")
    r.add_argument("--fmu", metavar="FILE", help="for the FMUs built like FILE (the runtime file it reads, "
                                                 "named after its build's Python; default: the FMUs "
                                                 "this railcart builds)")


def run(args) -> int:
    import sys

    from railcart.runtime import loader, register_python

    path = None
    if args.fmu:
        from railcart.fmi import check

        minor = check.fmu_target(args.fmu).get("python")
        if not minor:
            print(f"{args.fmu}: not a railcart FMU (it does not say which Python it was built with)",
                  file=sys.stderr)
            return 1
        path = loader.runtime_file(tuple(int(x) for x in minor.split(".")[:2]))
    if args.python:
        status, out = register_python.register_with(args.python, path)
        print(out, file=sys.stdout if status == 0 else sys.stderr)
        return status
    try:
        print(register_python.message(*register_python.register(path)))
    except ValueError as exc:
        print(exc, file=sys.stderr)
        return 1
    return 0
