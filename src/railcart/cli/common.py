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


def integer_type(least: int, not_integer: str, too_small: str):
    """An argparse type: a whole number >= least; the messages follow the text given (repr)."""

    def parse(text: str) -> int:
        try:
            n = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r}{not_integer}") from None
        if n < least:
            raise argparse.ArgumentTypeError(f"{text!r}{too_small}")
        return n

    return parse


#: a count of workers, evaluations, ...: 1 or more
count = integer_type(1, " is not a whole number", " must be at least 1")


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
    """railcart.system.DEFAULT_STEP (s) as help text shows it, imported only then (with the physics)."""

    def __str__(self) -> str:
        from railcart.system import DEFAULT_STEP

        return f"{DEFAULT_STEP:g}"


def step_option(p: argparse.ArgumentParser, help: str) -> None:
    """--step; ``%(default_step)s`` in help is the default communication step (railcart.system)."""
    action = p.add_argument("--step", type=positive, help=help)
    action.default_step = _DefaultStep()


def fmu_dir_option(p: argparse.ArgumentParser, built: bool = True) -> None:
    p.add_argument("--fmu-dir", help="where the FMUs are" + (" (and are built)" if built else "")
                   + ": default build/ of the checkout, else ./build")


def overwrite_option(p: argparse.ArgumentParser) -> None:
    """--overwrite: what it allows is railcart.files' rule 3, and only that."""
    p.add_argument("--overwrite", action="store_true",
                   help="replace an existing file at an output path even if it is not a result, summary or "
                        "image railcart wrote (never the file being run or read, never another output of "
                        "this command)")


class CommandFailed(Exception):
    """The command ran but did not succeed (a run failed); the message says why, on one line;
    status: the exit status (1; TIMEOUT_STATUS for a run stopped by --timeout)."""

    def __init__(self, message: str, status: int = 1):
        super().__init__(message)
        self.status = status


#: exit status of a command whose run was stopped by --timeout (as GNU timeout(1))
TIMEOUT_STATUS = 124


def study_run_options(p: argparse.ArgumentParser, what: str) -> None:
    """--timeout (per run) and --progress of railcart sweep and optimize."""
    p.add_argument("--timeout", type=positive, metavar="SECONDS",
                   help=f"wall-clock limit of each {what}: one past it is recorded as failed with the reason "
                        "(where it stopped), the others go on")
    p.add_argument("--progress", choices=("bar", "json", "none"),
                   help=f"bar: a progress bar on stderr (default, on a terminal); json: one JSON object per "
                        f"line on stderr for each finished {what} ({{\"run\", \"status\", \"done\", "
                        "\"total\", \"failed\", \"wall\"}) and a last one with \"end\": true; none: nothing")


def run_options(p: argparse.ArgumentParser) -> None:
    """--timeout, --progress and --fmi-logging (railcart simulate)."""
    p.add_argument("--timeout", type=positive, metavar="SECONDS",
                   help="stop the run after this much wall-clock time (checked between communication "
                        "steps): the FMUs are terminated and freed, the rows so far written, exit status "
                        f"{TIMEOUT_STATUS}")
    p.add_argument("--progress", choices=("bar", "json", "none"),
                   help="bar: a progress bar on stderr (default, on a terminal, for runs of 2000 steps or "
                        "more); json: one JSON object per line on stderr ({\"t\", \"stop_time\", "
                        "\"fraction\", \"wall\", \"rows\"}, at most every 1%% or 0.5 s, and a last one "
                        "with \"done\": true and \"status\"); none: nothing")
    p.add_argument("--fmi-logging", nargs="?", const="", metavar="CATEGORIES",
                   help="switch the FMUs' logging on (fmi2SetDebugLogging) for these log categories, comma "
                        "separated (default: all; e.g. logEvents,logStatusWarning) and write their messages "
                        "to stderr as [instance] category: message")
    p.add_argument("--fmi-log", metavar="FILE", help="write the FMUs' messages into FILE instead of stderr "
                   "(implies --fmi-logging: all categories unless it names some)")


def one_line(text: str) -> str:
    """text on one line: its lines joined by spaces (FMU messages may have several)."""
    return " ".join(line.strip() for line in str(text).splitlines() if line.strip())


def run_command(name: str, fn, args) -> int:
    """fn(args); any error ends in one line ``railcart NAME: error: ...`` on stderr (exit 1), with
    the traceback before it only under --debug; Ctrl-C is exit 130."""
    from railcart.cosim.engine.fmus import FMUCallError
    from railcart.cosim.scenarios.scenario import ScenarioError
    from railcart.physics.cart import ModelError

    try:
        return fn(args)
    except KeyboardInterrupt:
        print(f"railcart {name}: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:  # noqa: BLE001 - the one place where every error becomes a message
        if getattr(args, "debug", False):
            import traceback

            traceback.print_exc()
        if isinstance(exc, (ScenarioError, FMUCallError, ModelError, ValueError, OSError, CommandFailed)):
            text = str(exc) or type(exc).__name__
        else:  # not an error we foresaw: say what it is, and where to see more
            text = f"{type(exc).__name__}: {exc} (railcart {name} --debug shows where)"
        status = exc.status if isinstance(exc, CommandFailed) else 1
        print(f"railcart {name}: {'' if status == TIMEOUT_STATUS else 'error: '}{one_line(text)}",
              file=sys.stderr)
        return status
