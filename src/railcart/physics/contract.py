"""Python <-> C contracts: how every array or structure C shares with Python is declared once,
in Python, as data, and its C side generated from it and checked at load.

* ``Layout``: named fields of one array of doubles (generated as ``enum { PREFIX_name = offset,
  ..., PREFIX_LEN }``); ``c_enum``: named constants (return codes);
* ``Struct``: a C struct shared by address (generated as a ``typedef struct``; ``Struct.ctypes()``
  is its ctypes mirror, field for field);
* ``Header``: a generated header (its path and the function that prints it); the module that
  declares the contract writes it (``python -m <module>``), a test keeps it current;
* ``declare``: a library's functions (restype, argtypes) from a table;
* ``Check``: at load, what a library says it was built from (a ``const char *`` function of it)
  against the Python declaration's signature; a mismatch is a RuntimeError naming the first
  differing item, and the loader (``native.Library``) then refuses the library.

The contracts: the cart's arrays and return codes (``layout``: ``cart_c/layout.h``), the motor's
cfg, converter state and return codes (``motor_native``: ``motor_c/layout.h``), the motor's
parameters (``motor_layout``: ``motor_c/params.h``), the native plan (``runtime.plan``: ``plan.h``),
the master's C stream (``railcart.cosim`` ``cstream``: ``stream_c/layout.h``).
"""

from __future__ import annotations

import ctypes
import re
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path


@dataclass(frozen=True)
class Layout:
    """Named fields of one double array; (name, length) in order."""

    prefix: str  # of the C names: C_, S_, U_, O_, P_
    fields: tuple[tuple[str, int], ...]
    end: str = "LEN"  # the C name of the length: PREFIX_LEN

    def offset(self, name: str) -> int:
        k = 0
        for n, size in self.fields:
            if n == name:
                return k
            k += size
        raise KeyError(name)

    @property
    def length(self) -> int:
        return sum(size for _, size in self.fields)

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(n for n, _ in self.fields)

    def signature(self) -> str:
        return ",".join(n if size == 1 else f"{n}[{size}]" for n, size in self.fields)

    def enum(self) -> str:
        """``enum { PREFIX_name = offset, ..., PREFIX_LEN = length };``"""
        items, k = [], 0
        for name, size in self.fields:
            items.append(f"{self.prefix}{c_name(name)} = {k}")
            k += size
        items.append(f"{self.prefix}{self.end} = {k}")
        return "enum {\n    " + ",\n    ".join(items) + "\n};"


def c_enum(prefix: str, values: dict[str, int]) -> str:
    """``enum { PREFIXname = value, ... };`` (constants such as return codes)."""
    return "enum { " + ", ".join(f"{prefix}{name} = {value}" for name, value in values.items()) + " };"


def c_name(name: str) -> str:
    """q[1] -> q1, M_coupling -> M_coupling (a C identifier)."""
    return re.sub(r"\W", "", name)


def c_string(text: str) -> str:
    """A C string literal of text."""
    return '"' + text.replace("\\", "\\\\").replace('"', '\\"') + '"'


#: C types of Struct fields and their ctypes; a type ending in _fn is a function pointer, another
#: pointer type (``const rc_op *``) an address (c_void_p)
C_TYPES = {"uint32_t": ctypes.c_uint32, "int32_t": ctypes.c_int32, "int64_t": ctypes.c_int64,
           "double": ctypes.c_double, "void *": ctypes.c_void_p, "double *": ctypes.POINTER(ctypes.c_double)}


@dataclass(frozen=True)
class Field:
    """One field of a Struct: its C name and type, count (0: a scalar; a str: a constant of the
    Struct), comment; py: its name in Python when the C name is a Python keyword (``in``)."""

    name: str
    type: str
    count: int | str = 0
    comment: str = ""
    py: str | None = None
    address: bool = False  # a pointer Python sets as an address (c_void_p), not a ctypes POINTER

    def decl(self) -> str:
        sep = "" if self.type.endswith("*") else " "
        return f"{self.type}{sep}{self.name}" + (f"[{self.count}]" if self.count else "") + ";"


@dataclass(frozen=True)
class Struct:
    """A C struct shared by address: ``typedef struct { fields } name;`` and its ctypes mirror."""

    name: str
    fields: tuple[Field, ...]
    constants: tuple[tuple[str, int], ...] = ()  # (C name, value): what a count may name

    def ctypes(self) -> type[ctypes.Structure]:
        """The ctypes.Structure of the same fields (Python names), in order."""
        fields = []
        for f in self.fields:
            # a function pointer, or a pointer the Python side sets as an address
            t = ctypes.c_void_p if f.address or f.type.endswith("_fn") or f.type not in C_TYPES \
                and f.type.endswith("*") else C_TYPES[f.type]
            n = dict(self.constants)[f.count] if isinstance(f.count, str) else f.count
            fields.append((f.py or f.name, t * n if n else t))
        return type(self.name, (ctypes.Structure,), {"_fields_": fields, "__doc__": f"struct {self.name}"})

    def typedef(self) -> str:
        width = max(len(f.decl()) for f in self.fields if f.comment)
        return "\n".join(["typedef struct {",
                          *(f"    {f.decl():<{width}} /* {f.comment} */" if f.comment else f"    {f.decl()}"
                            for f in self.fields), f"}} {self.name};"])


@dataclass(frozen=True)
class Header:
    """A generated C header: where it lives and what prints it."""

    path: Path
    text: Callable[[], str]

    def current(self) -> bool:
        return self.path.read_text() == self.text()

    def write(self) -> None:
        self.path.write_text(self.text())
        print(f"wrote {self.path}")


@dataclass(frozen=True)
class Check:
    """At load: lib.<function>() (a const char *) must equal expected(), item by item (split by sep).

    message names a mismatch; it may use {path} (the library's file), {k} (the index of the first
    differing item), {c} and {py} (that item in C and in Python, '(end)' past the last), {c_all}.
    """

    function: str
    expected: Callable[[], str]
    sep: str
    message: str

    def __call__(self, lib: ctypes.CDLL) -> None:
        fn = getattr(lib, self.function)
        fn.argtypes, fn.restype = [], ctypes.c_char_p
        got, want = fn().decode(), self.expected()
        if got == want:
            return
        c_items, py_items = got.split(self.sep), want.split(self.sep)
        k = next((j for j, (a, b) in enumerate(zip(c_items, py_items)) if a != b),
                 min(len(c_items), len(py_items)))
        raise RuntimeError(self.message.format(
            path=getattr(lib, "railcart_path", "the library"), k=k, c_all=got,
            c=c_items[k] if k < len(c_items) else "(end)", py=py_items[k] if k < len(py_items) else "(end)"))


def declare(lib: ctypes.CDLL, functions: dict[str, tuple]) -> None:
    """Set argtypes and restype: functions maps a name to (restype, [argtypes])."""
    for name, (restype, argtypes) in functions.items():
        fn = getattr(lib, name)
        fn.restype, fn.argtypes = restype, list(argtypes)
