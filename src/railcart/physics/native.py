"""Native libraries: compiling C sources into a shared library, and loading it safely.

A library is named ``<stem>_<hash>.so`` (hash of its sources and compiler flags) and
looked up, in this order:

1. beside its sources (``railcart build`` puts one there; inside an FMU that is the
   FMU's own extraction folder);
2. in the cache folders: ``$RAILCART_CACHE_DIR``, else ``$XDG_CACHE_HOME/railcart``,
   else ``~/.cache/railcart``; then ``<tempdir>/railcart-<uid>``. It is compiled into
   the first usable one with ``$CC`` (default gcc) on first use, into a temporary
   file that ``os.replace`` puts in place atomically.

Trust rule: native code is loaded only from the folder of its sources or from a cache
folder owned by the current user (or root) that neither its group nor others may
write; a missing cache folder is created with mode 0o700. A cache folder or a .so
owned by someone else, or writable by group or others, is refused with a warning that
names it and says why, and the next place is tried. The .so is opened once, checked
through that descriptor (fstat) and loaded through it (``/proc/self/fd/N``), so the
file checked is the file loaded.

``Library`` is that loader: every C library of the project is one instance of it (the cart's
``compiled.LIBRARY``, the motor's ``motor_native.LIBRARY``), which builds, caches and loads it
and checks its contracts (``railcart.physics.contract``) at load.
"""

from __future__ import annotations

import ctypes
import hashlib
import logging
import os
import shutil
import stat
import subprocess
import tempfile
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

log = logging.getLogger("railcart")

CFLAGS = ("-O2", "-std=c99", "-fPIC", "-shared", "-ffp-contract=off", "-fno-math-errno")
RULE = ("native code is loaded only from the folder of its sources or from a folder owned by the "
        "current user that group and others cannot write")

_PROC_FD = Path("/proc/self/fd")
#: descriptors of the libraries loaded through /proc/self/fd, by (st_dev, st_ino): kept open
#: for the process's life, so that no later file gets a number the dynamic loader already knows
_open_fds: dict[tuple[int, int], int] = {}


class Untrusted(RuntimeError):
    """A folder or library file that the trust rule refuses (the message names it and why)."""


# ---- the trust rule ----------------------------------------------------------------------
def _owner_name(uid: int) -> str:
    try:
        import pwd

        return f" ({pwd.getpwuid(uid).pw_name})"
    except (ImportError, KeyError):
        return ""


def stat_problem(st: os.stat_result) -> str | None:
    """Why a file or folder with this stat may not hold native code, or None."""
    uid = os.geteuid()
    if st.st_uid not in (uid, 0):
        return (f"owned by uid {st.st_uid}{_owner_name(st.st_uid)}, not by the current user "
                f"(uid {uid}{_owner_name(uid)})")
    bits = st.st_mode & (stat.S_IWGRP | stat.S_IWOTH)
    if bits:
        who = {stat.S_IWGRP: "its group", stat.S_IWOTH: "others"}.get(bits, "group and others")
        return f"writable by {who} (mode {stat.S_IMODE(st.st_mode):#o})"
    return None


def folder_problem(folder: Path) -> str | None:
    """Why native code may not be loaded from (or compiled into) an existing folder, or None.

    A symlink is followed, and refused itself if someone else owns it (one planted in /tmp).
    """
    try:
        link = os.lstat(folder)
        st = os.stat(folder)
    except OSError as exc:
        return f"cannot be inspected ({exc.strerror})"
    if stat.S_ISLNK(link.st_mode) and link.st_uid not in (os.geteuid(), 0):
        return (f"is a symlink owned by uid {link.st_uid}{_owner_name(link.st_uid)}, "
                f"not by the current user (uid {os.geteuid()})")
    if not stat.S_ISDIR(st.st_mode):
        return "is not a folder"
    return stat_problem(st)


def file_problem(path: Path) -> str | None:
    """Why a library file may not be loaded, or None (owner and mode as for folders)."""
    try:
        st = os.stat(path)
    except OSError as exc:
        return f"cannot be inspected ({exc.strerror})"
    if not stat.S_ISREG(st.st_mode):
        return "is not a regular file"
    return stat_problem(st)


def refusal(kind: str, path: Path, why: str) -> str:
    return f"refused {kind} {path}: {why}; {RULE}"


def cache_dir() -> Path:
    """The user's cache folder for native libraries."""
    if os.environ.get("RAILCART_CACHE_DIR"):
        return Path(os.environ["RAILCART_CACHE_DIR"])
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "railcart"


def cache_dirs() -> tuple[Path, ...]:
    """The cache folders, in the order they are tried (cache_dir(), then the temp folder's)."""
    out = []
    for folder in (cache_dir(), Path(tempfile.gettempdir()) / f"railcart-{os.geteuid()}"):
        if folder not in out:
            out.append(folder)
    return tuple(out)


def ensure_cache_folder(folder: Path) -> Path:
    """The folder, created with mode 0o700 if missing; Untrusted if it exists and is refused."""
    folder = Path(folder)
    if not os.path.lexists(folder):
        folder.parent.mkdir(parents=True, exist_ok=True)
        try:
            os.mkdir(folder, 0o700)
            os.chmod(folder, 0o700)  # whatever the umask
        except FileExistsError:
            pass  # created meanwhile by someone: checked below
    problem = folder_problem(folder)
    if problem:
        raise Untrusted(refusal("cache folder", folder, problem))
    return folder


def open_library(path: Path, configure: Callable[[ctypes.CDLL], ctypes.CDLL] | None = None,
                 own_folder: bool = False) -> ctypes.CDLL:
    """Check the file and load it through the descriptor that was checked.

    Untrusted if the trust rule refuses the file; OSError if it does not load; whatever
    configure raises (it sets the argument types and checks the layouts). The CDLL gets
    the attribute ``railcart_path`` (the file's path). own_folder: the file lies beside its
    sources (inside an FMU: the folder the host extracted it to), so only its type is checked
    (a host's unzip under umask 002 leaves it group-writable).
    """
    path = Path(path)
    fd = os.open(path, os.O_RDONLY | os.O_CLOEXEC | os.O_NONBLOCK)  # a planted FIFO never blocks
    keep = False
    try:
        st = os.fstat(fd)
        problem = ("is not a regular file" if not stat.S_ISREG(st.st_mode)
                   else None if own_folder else stat_problem(st))
        if problem:
            raise Untrusted(refusal("native library", path, problem))
        if not _PROC_FD.is_dir():  # no /proc: load by path (the folder was checked)
            target = str(path)
        else:
            key = (st.st_dev, st.st_ino)
            if key in _open_fds:  # loaded before: the loader knows it by that descriptor
                target = f"/proc/self/fd/{_open_fds[key]}"
            else:
                target, keep = f"/proc/self/fd/{fd}", True
        try:
            lib = ctypes.CDLL(target)
        except OSError as exc:
            keep = False
            raise OSError(f"{path}: {exc}") from None
        if keep:
            _open_fds[(st.st_dev, st.st_ino)] = fd
    finally:
        if not keep:
            os.close(fd)
    lib.railcart_path = str(path)
    return configure(lib) if configure else lib


# ---- one library ------------------------------------------------------------------------
@dataclass(eq=False)
class Library:
    """C sources in source_dir that compile into one shared library ``<stem>_<hash>.so``: the one
    loader of every C library of the project (trust rule, build, cache, load).

    sources are hashed (all the files the build reads); compile lists those passed to
    the compiler (default: sources). configure declares the functions and runs the contract
    checks (railcart.physics.contract.Check) of a loaded library; ``get()`` loads it once and,
    when that fails, warns once: ``<unavailable>: <why>; <fallback>``; ``build_into`` (``railcart
    build``) says ``<what> not built (...); the FMU compiles it on first use or <built_fallback>``.
    """

    stem: str
    source_dir: Path
    sources: tuple[str, ...]
    compile: tuple[str, ...] | None = None
    cflags: tuple[str, ...] = CFLAGS
    ldlibs: tuple[str, ...] = ("-lm",)
    configure: Callable[[ctypes.CDLL], ctypes.CDLL] | None = None
    what: str = "native library"
    unavailable: str | None = None  # default: '<what> unavailable'
    fallback: str = "falling back to Python"
    built_fallback: str = "falls back to Python"
    _lib: ctypes.CDLL | None = field(default=None, init=False, repr=False)
    _reason: str | None = field(default=None, init=False, repr=False)

    def source_hash(self) -> str:
        """Hash of the sources and compiler flags (12 hex digits)."""
        h = hashlib.sha1()
        for name in self.sources:
            h.update(name.encode())
            h.update((Path(self.source_dir) / name).read_bytes())
        h.update(" ".join(self.cflags).encode())
        return h.hexdigest()[:12]

    def name(self) -> str:
        return f"{self.stem}_{self.source_hash()}.so"

    def compile_into(self, dest: Path, cc: str | None = None) -> Path:
        """Compile into dest/<name> (atomically: a temporary file, then os.replace); its path.

        RuntimeError with the compiler's message when that fails (dest then holds no new
        or partial file). dest is created if missing but not trust-checked: load() checks
        the cache folders (ensure_cache_folder), build_into gets the FMU's own folder.
        """
        cc = cc or os.environ.get("CC") or "gcc"
        if shutil.which(cc) is None:
            raise RuntimeError(f"no C compiler {cc!r} on PATH")
        dest = Path(dest)
        dest.mkdir(parents=True, exist_ok=True)
        target = dest / self.name()
        fd, tmp = tempfile.mkstemp(prefix=f".{self.stem}_", suffix=".so", dir=dest)
        os.close(fd)
        try:
            # relative names, run in the source folder: no path of this machine in the library
            files = list(self.compile or self.sources)
            cmd = [cc, *self.cflags, "-o", str(Path(tmp).resolve()), *files, *self.ldlibs]
            res = subprocess.run(cmd, capture_output=True, text=True, cwd=self.source_dir)
            if res.returncode != 0:
                raise RuntimeError(f"{' '.join(cmd)} failed:\n{res.stderr.strip()}")
            os.chmod(tmp, 0o755)  # not group/other-writable, whatever the umask
            os.replace(tmp, target)  # atomic: nobody sees half a file; a loaded one stays intact
        finally:
            if os.path.exists(tmp):
                os.unlink(tmp)
        return target

    def build_into(self, folder: Path, log=print) -> Path | None:
        """For ``railcart build``: compile into folder (the FMU's copy of the sources)."""
        try:
            path = self.compile_into(Path(folder))
            log(f"compiled {path.name}")
            return path
        except (RuntimeError, OSError) as exc:
            log(f"warning: {self.what} not built ({exc}); the FMU compiles it on first use "
                f"or {self.built_fallback}")
            return None

    def open(self, path: Path) -> ctypes.CDLL:
        """A library file checked by the trust rule, loaded and configured (contracts checked)."""
        return open_library(Path(path), self.configure)

    def get(self, quiet: bool = False) -> ctypes.CDLL | None:
        """The library, loaded on first use (load); None if unavailable, with a warning once unless
        quiet: why, and what the caller does instead."""
        if self._lib is not None or self._reason is not None:
            return self._lib
        try:
            lib, why = self.load()
        except (OSError, RuntimeError) as exc:  # e.g. no cache folder can be made
            lib, why = None, str(exc)
        if lib is not None:
            self._lib = lib
            return lib
        self._reason = f"{self.unavailable or self.what + ' unavailable'}: {why}"
        if not quiet:
            log.warning("%s; %s", self._reason, self.fallback)
        return None

    def available(self) -> bool:
        return self.get(quiet=True) is not None

    def unavailable_reason(self) -> str | None:
        self.get(quiet=True)
        return self._reason

    def load(self, configure: Callable[[ctypes.CDLL], ctypes.CDLL] | None = None
             ) -> tuple[ctypes.CDLL | None, str | None]:
        """(library, None), or (None, why not): beside the sources, else cached, else compiled;
        configured by configure (default: the library's own). Not cached (get() is).

        Every refusal by the trust rule is logged as a warning (it names path and reason).
        """
        configure = configure or self.configure
        name = self.name()
        errors: list[str] = []

        def refused(msg: str) -> None:
            if msg not in errors:
                log.warning("%s", msg)
                errors.append(msg)

        usable = []  # cache folders that exist and are trusted, or do not exist yet
        for folder in cache_dirs():
            if os.path.lexists(folder):
                problem = folder_problem(folder)
                if problem:
                    refused(refusal("cache folder", folder, problem))
                    continue
            usable.append(folder)
        for folder in (Path(self.source_dir), *usable):
            path = folder / name
            if not path.is_file():
                continue
            try:
                return open_library(path, configure, own_folder=folder == Path(self.source_dir)), None
            except Untrusted as exc:
                refused(str(exc))
            except (OSError, RuntimeError, AttributeError) as exc:
                errors.append(f"{path}: {exc}")
        for folder in usable:
            try:
                ensure_cache_folder(folder)
                return open_library(self.compile_into(folder), configure), None
            except Untrusted as exc:
                refused(str(exc))
            except (OSError, RuntimeError, AttributeError) as exc:
                errors.append(str(exc))
        return None, "; ".join(dict.fromkeys(errors)) or f"no place to compile {name}"  # each reason once
