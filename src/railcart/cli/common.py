"""What the commands share: option types, the --step option, running a command with clean errors."""

from __future__ import annotations

import argparse
import math
import sys


def positive(text: str) -> float:
    try:
        x = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not (math.isfinite(x) and x > 0):
        raise argparse.ArgumentTypeError(f"{text!r} must be a finite number > 0")
    return x


def ms_list(text: str) -> tuple[float, ...]:
    try:
        steps = tuple(float(x) * 1e-3 for x in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"{text!r}: give steps in ms separated by commas, e.g. 1,2,5") from None
    if not all(math.isfinite(h) and h > 0 for h in steps):
        raise argparse.ArgumentTypeError(f"{text!r}: every step must be a finite number of ms > 0")
    return steps


class _DefaultStep:
    """master.DEFAULT_STEP (s) as help text shows it, imported only then (the master loads numpy)."""

    def __str__(self) -> str:
        from railcart.cosim.master import DEFAULT_STEP

        return f"{DEFAULT_STEP:g}"


def step_option(p: argparse.ArgumentParser, help: str) -> None:
    """--step; ``%(default_step)s`` in help is the master's default communication step."""
    action = p.add_argument("--step", type=positive, help=help)
    action.default_step = _DefaultStep()


def fmu_dir_option(p: argparse.ArgumentParser, built: bool = True) -> None:
    p.add_argument("--fmu-dir", help="where the FMUs are" + (" (and are built)" if built else "")
                   + ": default build/ of the checkout, else ./build")


def run_command(name: str, fn, args) -> int:
    """fn(args) with the project's errors printed as one line on stderr (exit 1), Ctrl-C as 130."""
    from railcart.cosim.fmus import FMUCallError
    from railcart.cosim.scenario import ScenarioError
    from railcart.physics.cart import ModelError

    try:
        return fn(args)
    except (ScenarioError, FMUCallError, ModelError, ValueError, FileNotFoundError) as exc:
        print(f"railcart {name}: error: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print(f"railcart {name}: interrupted", file=sys.stderr)
        return 130
