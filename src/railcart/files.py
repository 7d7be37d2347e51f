"""Every file railcart writes: written whole or not at all, and never over what it must not replace.

Writing. ``replacing(path)`` hands out a new temporary file beside ``path`` (the same folder, a
hidden name that ends in path's extension, for the writers that choose their format by it:
matplotlib, pillow, ffmpeg, scipy's savemat); when the block completes, the file is flushed to
disk and renamed onto ``path`` (``os.replace``, atomic within a file system). A reader, a crash,
Ctrl-C or a full disk therefore sees the old file or the new one, never a part of one: a failure
removes the temporary file and leaves the old file (or none). ``write_bytes`` and ``write_text``
are the same for data in memory. An error of the file system raises ``OutputError`` naming the
path and why (``No space left on device``).

Checking, before anything runs (``check_outputs``, ``check_folder``). An output path is refused,
naming it, when it

1. is a file the command reads (the scenario or study being run, its base scenario, the result
   file being plotted), also through another name (a symlink, a hard link);
2. is another output of the same command (``-o r.csv --summary r.csv``);
3. is an existing file that is not a file railcart writes there, judged by extension *and*
   content: a result table (CSV with ``time`` or ``time [s]`` as its first column; MAT, the
   Modelica layout in MATLAB v4 or MATLAB 5; Parquet; an optimization's pareto.csv,
   ``evaluation`` first), a summary (JSON of railcart's keys, a study's summary.txt), an image or
   film (PNG, SVG, PDF, GIF, MP4, ...). A TOML file, an FMU, an SSP archive, a CSV of another
   program, anything else is refused; an empty file holds nothing and may be replaced;
4. cannot be created: a folder where a file is to go, a part of the path that is a regular file
   (``notes.txt/r.csv``), a folder without write permission.

``overwrite=True`` (the command line's ``--overwrite``) lifts rule 3 only: the user names a file
and says it may go. Rules 1, 2 and 4 hold always.

Standard library only: every layer may write through this module.
"""

from __future__ import annotations

import json
import os
import secrets
import stat
import zipfile
from collections.abc import Iterable, Iterator
from contextlib import contextmanager
from pathlib import Path


class OutputError(ValueError):
    """An output path that is refused, or a file that could not be written; names the path."""


# ---- writing ------------------------------------------------------------------------------------
@contextmanager
def replacing(path: str | Path) -> Iterator[Path]:
    """A temporary file beside path (created empty) to write; renamed onto path when the block
    completes, removed when it raises. OSError (full disk, permissions) becomes OutputError."""
    path = Path(path)
    make_folder(path.parent)
    tmp = _temporary(path)
    try:
        yield tmp
        _finish(tmp, path)
    except BaseException as exc:
        tmp.unlink(missing_ok=True)
        if isinstance(exc, OSError):
            raise OutputError(cannot_write(path, exc)) from exc
        raise


def write_bytes(path: str | Path, data: bytes) -> Path:
    """data as the whole content of path (``replacing``); the path."""
    path = Path(path)
    with replacing(path) as tmp, open(tmp, "wb") as f:
        f.write(data)
    return path


def write_text(path: str | Path, text: str, encoding: str = "utf-8") -> Path:
    """text as the whole content of path (``replacing``), LF line endings; the path."""
    return write_bytes(path, text.encode(encoding))


def cannot_write(path: Path, exc: OSError) -> str:
    """The message of a file that could not be written: the path, the reason, what is left."""
    reason = os.strerror(exc.errno) if exc.errno else (str(exc) or type(exc).__name__)
    left = "the file there is unchanged" if path.exists() else "no file was left there"
    return f"{path}: cannot be written: {reason}; {left}"


def make_folder(folder: str | Path) -> Path:
    """folder and its parents, created if missing; OutputError naming the part in the way."""
    folder = Path(folder)
    problem = _creatable(folder, folder=True)
    if problem:
        raise OutputError(problem)
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(f"{folder}: cannot be created: {os.strerror(exc.errno) if exc.errno else exc}") \
            from exc
    return folder


def _temporary(path: Path) -> Path:
    """A new, empty, hidden file beside path whose name ends in path's extension (mode as a
    plain open gives it: 0666 less the umask)."""
    stem = path.stem[:120]
    for _ in range(100):
        tmp = path.with_name(f".{stem}.{secrets.token_hex(4)}.tmp{path.suffix}")
        try:
            fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
        except FileExistsError:
            continue
        except OSError as exc:
            raise OutputError(cannot_write(path, exc)) from exc
        os.close(fd)
        return tmp
    raise OutputError(f"{path}: cannot be written: no free temporary name beside it")


def _finish(tmp: Path, path: Path) -> None:
    """tmp flushed to disk, given the mode of the file it replaces, renamed onto path."""
    with open(tmp, "rb+") as f:
        os.fsync(f.fileno())
    try:
        st = os.stat(path)
    except OSError:
        st = None
    if st is not None and stat.S_ISREG(st.st_mode):
        os.chmod(tmp, stat.S_IMODE(st.st_mode))
    os.replace(tmp, path)
    try:  # the rename itself on disk (best effort: not every file system has folder handles)
        fd = os.open(path.parent, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def temporary_files(folder: str | Path) -> list[Path]:
    """The temporary files ``replacing`` left in folder when its process was killed."""
    return [p for p in Path(folder).glob(".*.tmp*") if p.is_file() and ".tmp" in p.name]


# ---- what a file is -----------------------------------------------------------------------------
#: kinds of file railcart writes: kind -> extensions
KINDS = {
    "csv": (".csv",), "mat": (".mat",), "parquet": (".parquet", ".pq"), "json": (".json",),
    "txt": (".txt",), "png": (".png",), "svg": (".svg",), "svgz": (".svgz",), "pdf": (".pdf",),
    "eps": (".eps", ".ps"), "jpg": (".jpg", ".jpeg"), "tif": (".tif", ".tiff"), "webp": (".webp",),
    "gif": (".gif",), "mp4": (".mp4",), "fmu": (".fmu",), "ssp": (".ssp",),
    "toml": (".toml",),
}
RESULTS = ("csv", "mat", "parquet")  # result tables
IMAGES = ("png", "svg", "svgz", "pdf", "eps", "jpg", "tif", "webp")  # matplotlib's figures
FILMS = ("gif", "mp4")
#: what an output may replace unless told otherwise: every kind but FMUs and SSP archives
ANY_OUTPUT = (*RESULTS, "json", "txt", *IMAGES, *FILMS)
_BY_EXTENSION = {ext: kind for kind, exts in KINDS.items() for ext in exts}
#: keys of the JSON files railcart writes (a run's summary, a study's summary, study.json,
#: railcart bench --json)
_JSON_KEYS = ({"scenario", "status"}, {"study", "runs"}, {"fingerprint", "runs"}, {"info", "rows"})
_SNIFF = 1 << 16  # bytes read to tell a text file
#: the first bytes of a TOML file railcart writes (a study's base scenario)
TOML_MARK = b"# written by railcart sweep:"


def kind(path: str | Path) -> str | None:
    """The kind of file railcart writes that path is, by its extension *and* its content (a key
    of KINDS), or None: not a file railcart writes (or unreadable)."""
    path = Path(path)
    k = _BY_EXTENSION.get(path.suffix.lower())
    if k is None:
        return None
    try:
        with open(path, "rb") as f:
            head = f.read(_SNIFF)
            f.seek(max(0, os.fstat(f.fileno()).st_size - 4))
            tail = f.read(4)
    except OSError:
        return None
    return k if _looks_like(k, path, head, tail) else None


def _looks_like(k: str, path: Path, head: bytes, tail: bytes) -> bool:
    if k == "csv":  # railcart's (plain names, or name [unit]) and fmpy's results: time first; pareto.csv
        first = head.split(b"\n", 1)[0].lstrip(b"\xef\xbb\xbf").split(b",", 1)[0].strip().strip(b'"')
        return first in (b"time", b"time [s]") or (first == b"evaluation" and path.name == "pareto.csv")
    if k == "mat" and _modelica_result(head):
        return True
    if k == "json":
        try:
            data = json.loads(path.read_bytes())
        except (OSError, ValueError, RecursionError):
            return False
        return isinstance(data, dict) and any(keys <= set(data) for keys in _JSON_KEYS)
    if k == "toml":  # a study's base.toml (railcart.study.rerun), never a file the user wrote
        return head.startswith(TOML_MARK)
    if k == "txt":  # a study's summary.txt
        return b"\nruns: " in head and b" recorded" in head
    if k in ("fmu", "ssp"):
        member = "modelDescription.xml" if k == "fmu" else "SystemStructure.ssd"
        try:
            with zipfile.ZipFile(path) as z:
                return member in z.namelist()
        except (OSError, zipfile.BadZipFile):
            return False
    signatures = {
        "mat": (b"MATLAB 5.0 MAT-file",), "parquet": (b"PAR1",), "png": (b"\x89PNG\r\n\x1a\n",),
        "pdf": (b"%PDF-",), "eps": (b"%!PS",), "jpg": (b"\xff\xd8\xff",), "tif": (b"II*\x00", b"MM\x00*"),
        "svgz": (b"\x1f\x8b",), "gif": (b"GIF87a", b"GIF89a"),
    }
    if k in signatures:
        return head.startswith(signatures[k]) and (k != "parquet" or tail == b"PAR1")
    if k == "svg":
        return head.lstrip().startswith((b"<?xml", b"<svg", b"<!--")) and b"<svg" in head
    if k == "webp":
        return head[:4] == b"RIFF" and head[8:12] == b"WEBP"
    if k == "mp4":
        return head[4:8] == b"ftyp"
    return False


def _modelica_result(head: bytes) -> bool:
    """A MATLAB v4 file whose first matrix is ``Aclass``: the result layout of Dymola, OpenModelica,
    OMSimulator and railcart (a v4 header: type, rows, columns, imaginary flag, name length;
    little-endian: the type's thousands digit 0)."""
    if len(head) < 27:
        return False
    mopt, _, _, imag, namlen = (int.from_bytes(head[i:i + 4], "little") for i in range(0, 20, 4))
    return mopt < 1000 and imag == 0 and namlen == 7 and head[20:27] == b"Aclass\x00"


def describe(path: str | Path) -> str:
    """What an existing file is, for a message: 'a TOML file', 'an FMU', 'a CSV file whose first
    column is not time', ..."""
    path = Path(path)
    suffix = path.suffix.lower()
    named = {".toml": "a TOML file (a scenario or a study?)", ".py": "a Python file", ".c": "a C file",
             ".md": "a Markdown file", ".h": "a C header"}
    if suffix in named:
        return named[suffix]
    try:
        z = zipfile.ZipFile(path)
    except (OSError, zipfile.BadZipFile):
        z = None
    if z is not None:
        with z:
            names = set(z.namelist())
        if "modelDescription.xml" in names:
            return "an FMU"
        if "SystemStructure.ssd" in names:
            return "an SSP archive"
        return "a zip archive"
    k = _BY_EXTENSION.get(suffix)
    if k == "csv":
        return "a CSV file whose first column is not time (not a result)"
    if k == "json":
        return "a JSON file that is not a summary railcart wrote"
    if k is not None:
        return f"a {suffix} file whose content is not {k.upper()}"
    return f"a file of its own ({suffix or 'no extension'})"


# ---- checking outputs before a run --------------------------------------------------------------
def _creatable(path: Path, folder: bool = False) -> str | None:
    """Why path cannot be created as a file (or, folder=True, as a folder), None if it can: a
    part of it that is a file, a folder in the way of a file, no permission to write."""
    try:
        st = os.stat(path)
    except OSError:
        st = None
    if st is not None:
        if folder and not stat.S_ISDIR(st.st_mode):
            return f"{path}: is a file, not a folder"
        if not folder and stat.S_ISDIR(st.st_mode):
            return f"{path}: is a folder, not a file"
        if folder and not os.access(path, os.W_OK | os.X_OK):
            return f"{path}: no permission to write into this folder"
        return None
    for parent in path.absolute().parents:
        try:
            st = os.stat(parent)
        except OSError:
            continue
        if not stat.S_ISDIR(st.st_mode):
            return f"{path}: cannot be created: {parent} is a file, not a folder"
        if not os.access(parent, os.W_OK | os.X_OK):
            return f"{path}: cannot be created: no permission to write into {parent}"
        return None
    return None


def same_file(a: str | Path, b: str | Path) -> bool:
    """Whether a and b name the same file: the same inode when both exist, else the same real
    path (symlinks resolved)."""
    try:
        return os.path.samefile(a, b)
    except OSError:
        return os.path.realpath(a) == os.path.realpath(b)


def _labelled(items) -> list[tuple[str, Path]]:
    out = []
    for item in items:
        if isinstance(item, tuple):
            label, path = item
        else:
            label, path = "", item
        if path is not None:
            out.append((label, Path(path)))
    return out


def _name(label: str, path: Path) -> str:
    return f"{label} {path}" if label else str(path)


def check_outputs(outputs: Iterable, inputs: Iterable = (), overwrite: bool = False,
                  kinds: dict[Path, tuple[str, ...]] | None = None) -> None:
    """Refuse (OutputError naming the path) an output that breaks a rule of this module.

    outputs, inputs: paths or (label, path) pairs; a label ('-o', '--summary', 'the scenario')
    names the path in messages; None is skipped. kinds: for an output, the kinds of existing file
    it may replace (default ANY_OUTPUT). overwrite lifts rule 3 (existing foreign files) only."""
    outs, ins = _labelled(outputs), _labelled(inputs)
    kinds = {Path(k): v for k, v in (kinds or {}).items()}
    for label, path in outs:  # 1. never over an input
        for in_label, src in ins:
            if same_file(path, src):
                what = f"{in_label} ({src})" if in_label else f"an input of this command ({src})"
                raise OutputError(f"{_name(label, path)}: is {what}; railcart never writes over what it "
                                  "reads (not even with --overwrite)")
    for k, (label, path) in enumerate(outs):  # 2. each output its own file
        for other_label, other in outs[:k]:
            if same_file(path, other):
                raise OutputError(f"{_name(label, path)}: is also {_name(other_label, other)}; each output "
                                  "of a command needs its own file (not even --overwrite changes this)")
    for label, path in outs:
        problem = _creatable(path)  # 4. can be created
        if problem:
            raise OutputError(f"{label} {problem}" if label else problem)
        if overwrite or not path.is_file():  # 3. replaces only its own kind of file
            continue
        if os.stat(path).st_size == 0:
            continue
        allowed = kinds.get(path, ANY_OUTPUT)
        found = kind(path)
        if found not in allowed:
            what = describe(path) if found in (None, "fmu", "ssp") else \
                f"a {found.upper()} file railcart wrote, but not of the kind written there"
            raise OutputError(f"{_name(label, path)}: exists and is {what}; railcart replaces only the "
                              "files it wrote: choose another name, remove it, or give --overwrite to "
                              "replace it")


def check_folder(folder: str | Path, label: str = "", inputs: Iterable = ()) -> Path:
    """An output folder: it exists as a folder or can be created, and is none of the inputs;
    OutputError naming it otherwise. Returns it as a Path."""
    folder = Path(folder)
    for in_label, src in _labelled(inputs):
        if same_file(folder, src):
            what = f"{in_label} ({src})" if in_label else f"an input of this command ({src})"
            raise OutputError(f"{_name(label, folder)}: is {what}, not a folder for the results")
    problem = _creatable(folder, folder=True)
    if problem:
        raise OutputError(f"{label} {problem}" if label else problem)
    return folder
