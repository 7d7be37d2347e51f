"""Native wrapper around pythonfmu's binary (linux64). See wrapper.c."""

from __future__ import annotations


def install(entries: dict, model: str, cls, tmp, log=print) -> None:
    """Replace binaries/linux64/<model>.so by the wrapper; keep pythonfmu's inside."""
    # TODO(issue 2/4): compile and add the wrapper (in progress)
