"""railcart command line: a thin layer over the Python API, one module per command.

Each command module has ``NAME``, ``add(subparsers)`` (its options) and ``run(args) -> int``;
``COMMANDS`` lists them in the order of ``railcart --help``: demo, simulate, sweep, optimize,
plot, animate, verify, error, build, register_python, check_fmu, bench; ``common`` holds what
they share (option types, --step, clean errors). Importing this package loads no numpy, fmpy,
scipy or matplotlib: a command imports what it uses when it runs (``railcart --help`` stays fast).
"""

from __future__ import annotations

import argparse
import importlib
import sys

#: command modules of this package, in the order of the help text
COMMANDS = ("demo", "simulate", "sweep", "optimize", "plot", "animate", "verify", "error", "build",
            "register_python", "check_fmu", "bench")


def version() -> str:
    """``railcart <version> (<where the package and its data are>; Python <version>)``."""
    import platform
    from importlib import metadata

    from railcart import paths

    try:
        v = metadata.version("railcart")
    except metadata.PackageNotFoundError:
        v = "(not installed)"
    py = f"{platform.python_implementation()} {platform.python_version()}"
    return f"railcart {v} ({paths.describe()}; {py})"


class _Version(argparse.Action):
    """--version: prints version() (computed only when asked) and exits."""

    def __init__(self, option_strings, dest=argparse.SUPPRESS, default=argparse.SUPPRESS, help=None):
        super().__init__(option_strings, dest=dest, default=default, nargs=0, help=help)

    def __call__(self, parser, namespace, values, option_string=None):
        print(version())
        parser.exit()


def _modules():
    return [importlib.import_module(f"{__name__}.{name}") for name in COMMANDS]


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="railcart", description="Rail-guided cart with rope-suspended payload: "
                                "6-DOF model as FMI 2.0 co-simulation FMUs and their master.")
    p.add_argument("--version", action=_Version, help="print the version, where railcart and its data are, "
                   "the Python, and exit")
    p.add_argument("--debug", action="store_true", help="on an error, also print its traceback")
    sub = p.add_subparsers(dest="command", metavar="COMMAND")
    for module in _modules():
        module.add(sub)
    for command in sub.choices.values():  # also after the command: railcart simulate x --debug
        command.add_argument("--debug", action="store_true", default=argparse.SUPPRESS,
                             help="on an error, also print its traceback")
    return p


def main(argv: list[str] | None = None) -> int:
    from .common import run_command

    argv = sys.argv[1:] if argv is None else list(argv)
    modules = {m.NAME: m for m in _modules()}
    own = [m for m in modules.values() if getattr(m, "OWN_ARGUMENTS", False)]
    for module in own:  # commands that parse their own options (railcart bench --help)
        if argv[:1] == [module.NAME]:
            return module.run_argv(argv[1:])
    args = parser().parse_args(argv)
    if args.command is None:
        parser().print_help()
        return 2
    return run_command(args.command, modules[args.command].run, args)
