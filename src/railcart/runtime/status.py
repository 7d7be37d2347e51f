"""FMI 2.0 statuses, one definition for Python: the values of fmi2Status (fmi2FunctionTypes.h).

The slave reports them through its hidden Integer ``_status``, which the wrapper reads as an
fmi2Status; tests/test_hardening.py compiles against the FMI header to check the values.
"""

from __future__ import annotations

from enum import IntEnum


class Status(IntEnum):
    OK = 0
    WARNING = 1
    DISCARD = 2
    ERROR = 3
    FATAL = 4
    PENDING = 5

    @property
    def label(self) -> str:
        """"ok", "warning", ... as hosts print them."""
        return self.name.lower()


OK, WARNING, DISCARD, ERROR, FATAL, PENDING = Status
