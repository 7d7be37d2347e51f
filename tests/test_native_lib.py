"""Loading native code (railcart.physics.native): the trust rule and atomic compiles.

A "planted" library with the compiled stepper's name, whose constructor writes a marker
file when it is loaded, stands for foreign code: it must never run. Where the rule
refuses a folder or file, the warning names it and why, and loading falls back (to the
next cache folder, else to the scipy reference). Each test runs compiled.LIBRARY.get() with the
sources copied to a folder without a library, an own cache folder and temp folder, and
(unless it needs one) no compiler.
"""

from __future__ import annotations

import logging
import os
import shutil
import stat
import subprocess
import threading
from pathlib import Path

import pytest

from railcart.physics import compiled, native
from railcart.physics import motor_native as mn

pytestmark = pytest.mark.skipif(shutil.which("gcc") is None, reason="no gcc to build test libraries")

PLANTED_C = (Path(__file__).parent / "native" / "planted.c").read_text()
OTHER_UID = 65534  # nobody
as_root = pytest.mark.skipif(os.geteuid() != 0, reason="creating another user's folder needs root")


@pytest.fixture(scope="module")
def planted_so(tmp_path_factory) -> Path:
    d = tmp_path_factory.mktemp("planted")
    (d / "planted.c").write_text(PLANTED_C)
    subprocess.run(["gcc", "-shared", "-fPIC", "-o", str(d / "planted.so"), str(d / "planted.c")],
                   check=True)
    return d / "planted.so"


@pytest.fixture
def env(monkeypatch, tmp_path):
    """compiled.LIBRARY.get() from scratch: sources without a library, cache in tmp_path, no compiler."""
    src = tmp_path / "src" / "cart_c"
    src.mkdir(parents=True)
    for name in compiled.SOURCES:
        shutil.copy(compiled.SOURCE_DIR / name, src / name)
    tmp = tmp_path / "tmp"
    tmp.mkdir(mode=0o700)
    monkeypatch.setattr(compiled.LIBRARY, "source_dir", src)
    monkeypatch.setattr(compiled.LIBRARY, "_lib", None)
    monkeypatch.setattr(compiled.LIBRARY, "_reason", None)
    monkeypatch.setattr("tempfile.tempdir", str(tmp))
    monkeypatch.setenv("RAILCART_CACHE_DIR", str(tmp_path / "cache"))
    monkeypatch.setenv("CC", str(tmp_path / "no-such-cc"))
    monkeypatch.setenv("RAILCART_PLANTED_MARKER", str(tmp_path / "marker"))

    class Env:
        source = src
        cache = tmp_path / "cache"
        fallback = tmp / f"railcart-{os.geteuid()}"
        marker = tmp_path / "marker"

        @staticmethod
        def use_compiler():
            monkeypatch.delenv("CC")

    return Env


def _plant(planted_so: Path, folder: Path, mode: int = 0o755) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    target = folder / compiled.LIBRARY.name()
    shutil.copy(planted_so, target)
    os.chmod(target, mode)
    return target


def _refused(caplog, path: Path, why: str) -> None:
    """The warning names the path and why, and so does the reason the stepper is unavailable."""
    msgs = [r.getMessage() for r in caplog.records if r.levelno >= logging.WARNING]
    assert any("refused" in m and str(path) in m and why in m for m in msgs), msgs


# ---- folders -----------------------------------------------------------------------------
@pytest.mark.parametrize("mode, why", [
    (0o777, "writable by group and others (mode 0o777)"),
    (0o775, "writable by its group (mode 0o775)"),
    (0o757, "writable by others (mode 0o757)"),
    (0o1777, "writable by group and others (mode 0o1777)"),  # a shared folder like /tmp
])
def test_cache_folder_writable_by_others_is_refused(env, planted_so, caplog, mode, why):
    _plant(planted_so, env.cache)
    os.chmod(env.cache, mode)
    with caplog.at_level(logging.WARNING, logger="railcart"):
        assert compiled.LIBRARY.get(quiet=True) is None
    assert not env.marker.exists(), "the planted library was loaded"
    _refused(caplog, env.cache, why)
    reason = compiled.LIBRARY.unavailable_reason()
    assert str(env.cache) in reason and why in reason


@as_root
def test_cache_folder_owned_by_another_user_is_refused(env, planted_so, caplog):
    so = _plant(planted_so, env.cache)
    os.chown(so, OTHER_UID, OTHER_UID)
    os.chown(env.cache, OTHER_UID, OTHER_UID)
    os.chmod(env.cache, 0o755)
    with caplog.at_level(logging.WARNING, logger="railcart"):
        assert compiled.LIBRARY.get(quiet=True) is None
    assert not env.marker.exists(), "the planted library was loaded"
    _refused(caplog, env.cache, f"owned by uid {OTHER_UID}")


@as_root
def test_temp_folder_created_first_by_another_user_is_refused(env, planted_so, caplog):
    """The attack of issue 8: /tmp/railcart-<uid> made by someone else, with a library in it."""
    _plant(planted_so, env.fallback)
    for p in (env.fallback, env.fallback / compiled.LIBRARY.name()):
        os.chown(p, OTHER_UID, OTHER_UID)
    os.chmod(env.fallback, 0o777)
    with caplog.at_level(logging.WARNING, logger="railcart"):
        assert compiled.LIBRARY.get(quiet=True) is None
    assert not env.marker.exists(), "the planted library was loaded"
    _refused(caplog, env.fallback, f"owned by uid {OTHER_UID}")


@as_root
def test_temp_folder_symlink_planted_by_another_user_is_refused(env, caplog):
    mine = env.cache.parent / "mine"
    mine.mkdir(mode=0o700)
    env.fallback.symlink_to(mine)
    os.lchown(env.fallback, OTHER_UID, OTHER_UID)
    env.cache.mkdir(mode=0o777)
    os.chmod(env.cache, 0o777)
    env.use_compiler()
    with caplog.at_level(logging.WARNING, logger="railcart"):
        assert compiled.LIBRARY.get(quiet=True) is None
    assert list(mine.iterdir()) == []
    _refused(caplog, env.fallback, f"is a symlink owned by uid {OTHER_UID}")


@pytest.mark.slow  # compiles a library
def test_missing_cache_folder_is_created_private_whatever_the_umask(env):
    env.use_compiler()
    old = os.umask(0)
    try:
        lib = compiled.LIBRARY.get(quiet=True)
    finally:
        os.umask(old)
    assert lib is not None
    assert stat.S_IMODE(os.stat(env.cache).st_mode) == 0o700
    so = env.cache / compiled.LIBRARY.name()
    assert stat.S_IMODE(os.stat(so).st_mode) & 0o022 == 0
    assert lib.railcart_path == str(so)


@pytest.mark.slow  # compiles a library
def test_refused_cache_folder_falls_back_to_a_private_temp_folder(env, caplog):
    env.use_compiler()
    env.cache.mkdir()
    os.chmod(env.cache, 0o777)
    with caplog.at_level(logging.WARNING, logger="railcart"):
        lib = compiled.LIBRARY.get(quiet=True)
    assert not (env.cache / compiled.LIBRARY.name()).exists()  # nothing compiled into the refused one
    assert lib is not None and lib.railcart_path == str(env.fallback / compiled.LIBRARY.name())
    assert stat.S_IMODE(os.stat(env.fallback).st_mode) == 0o700
    _refused(caplog, env.cache, "writable by group and others")


@pytest.mark.slow  # compiles a library
def test_good_private_cache_folder_is_used(env, caplog):
    env.cache.mkdir(mode=0o700)
    so = compiled.LIBRARY.compile_into(env.cache, cc="gcc")
    with caplog.at_level(logging.WARNING, logger="railcart"):
        lib = compiled.LIBRARY.get()
    assert lib is not None and lib.railcart_path == str(so)  # no compiler: it must be that one
    assert not caplog.records
    from railcart.physics.cart import Cart
    from railcart.physics.parameters import DEFAULTS

    assert compiled.CompiledStepper(Cart(DEFAULTS), lib=lib).compute_outputs().shape == (compiled.N_OUT,)


# ---- files -------------------------------------------------------------------------------
@pytest.mark.parametrize("mode, why", [(0o775, "writable by its group (mode 0o775)"),
                                       (0o757, "writable by others (mode 0o757)"),
                                       (0o666, "writable by group and others (mode 0o666)")])
def test_library_writable_by_others_in_a_good_folder_is_refused(env, planted_so, caplog, mode, why):
    so = _plant(planted_so, env.cache, mode)
    os.chmod(env.cache, 0o700)
    with caplog.at_level(logging.WARNING, logger="railcart"):
        assert compiled.LIBRARY.get(quiet=True) is None
    assert not env.marker.exists(), "the planted library was loaded"
    _refused(caplog, so, why)


@as_root
def test_library_owned_by_another_user_is_refused_also_through_a_symlink(env, planted_so, caplog):
    env.cache.mkdir(mode=0o700)
    elsewhere = env.cache.parent / "elsewhere"
    elsewhere.mkdir()
    foreign = _plant(planted_so, elsewhere)
    os.chown(foreign, OTHER_UID, OTHER_UID)
    (env.cache / compiled.LIBRARY.name()).symlink_to(foreign)
    with caplog.at_level(logging.WARNING, logger="railcart"):
        assert compiled.LIBRARY.get(quiet=True) is None
    assert not env.marker.exists(), "the planted library was loaded"
    _refused(caplog, env.cache / compiled.LIBRARY.name(), f"owned by uid {OTHER_UID}")


def test_library_beside_the_sources_is_used_first(env, caplog):
    so = compiled.LIBRARY.compile_into(env.source, cc="gcc")  # as railcart build does (build_into)
    env.cache.mkdir()
    os.chmod(env.cache, 0o777)  # refused, but not needed
    with caplog.at_level(logging.WARNING, logger="railcart"):
        lib = compiled.LIBRARY.get(quiet=True)
    assert lib is not None and lib.railcart_path == str(so)


def test_group_writable_library_beside_the_sources_is_used(env, caplog):
    """Beside its sources is the FMU's own folder, where the host unzipped it: a umask of 002 leaves
    the file group-writable, and that is the host's choice, not a foreign plant."""
    so = compiled.LIBRARY.compile_into(env.source, cc="gcc")
    os.chmod(so, 0o775)
    with caplog.at_level(logging.WARNING, logger="railcart"):
        lib = compiled.LIBRARY.get(quiet=True)
    assert lib is not None and lib.railcart_path == str(so)
    assert "refused" not in caplog.text


def test_refused_library_falls_back_to_the_scipy_reference_with_a_warning(env, planted_so, caplog):
    from railcart.physics.cart import Inputs
    from railcart.physics.run import simulate

    _plant(planted_so, env.cache)
    os.chmod(env.cache, 0o777)
    with caplog.at_level(logging.WARNING, logger="railcart"):
        out = simulate(0.02, 0.01, Inputs(M1=1000.0), solver="compiled")
    assert not env.marker.exists()
    assert "refused cache folder" in caplog.text and "unavailable" in caplog.text
    ref = simulate(0.02, 0.01, Inputs(M1=1000.0), solver="radau")
    assert list(out["v_cart"]) == list(ref["v_cart"])


def test_motor_library_follows_the_same_rule(env, planted_so, monkeypatch, caplog):
    src = mn.copy_sources(env.source.parent)
    monkeypatch.setattr(mn.LIBRARY, "source_dir", src)
    monkeypatch.setattr(mn.LIBRARY, "_lib", None)
    monkeypatch.setattr(mn.LIBRARY, "_reason", None)
    env.cache.mkdir()
    shutil.copy(planted_so, env.cache / mn.LIBRARY.name())
    os.chmod(env.cache, 0o775)
    with caplog.at_level(logging.WARNING, logger="railcart"):
        assert mn.LIBRARY.get(quiet=True) is None
    assert not env.marker.exists()
    _refused(caplog, env.cache, "writable by its group")


# ---- the rule's messages -----------------------------------------------------------------
def test_problems_name_the_reason(tmp_path):
    d = tmp_path / "d"
    d.mkdir(mode=0o700)
    assert native.folder_problem(d) is None
    os.chmod(d, 0o770)
    assert native.folder_problem(d) == "writable by its group (mode 0o770)"
    f = tmp_path / "f.so"
    f.write_bytes(b"")
    os.chmod(f, 0o644)
    assert native.file_problem(f) is None and native.folder_problem(f) == "is not a folder"
    assert native.file_problem(d) == "is not a regular file"
    assert "cannot be inspected" in native.folder_problem(tmp_path / "missing")
    with pytest.raises(native.Untrusted, match=rf"refused cache folder {d}: writable by its group"):
        native.ensure_cache_folder(d)


# ---- atomic compiles ---------------------------------------------------------------------
def _motor_library(tmp_path) -> native.Library:
    src = mn.copy_sources(tmp_path / "motor_src")
    return native.Library("railcart_motor", src, mn.SOURCES, compile=mn.COMPILE)


def _leftovers(folder: Path) -> list[str]:
    return [p.name for p in folder.iterdir() if p.name.startswith(".")]


def test_compile_replaces_the_file_and_never_writes_into_a_loaded_one(tmp_path):
    lib = _motor_library(tmp_path)
    out = tmp_path / "out"
    first = lib.compile_into(out)
    fd = os.open(first, os.O_RDONLY)  # as a process that has it loaded
    try:
        before = os.pread(fd, 1 << 20, 0)
        second = lib.compile_into(out)
        assert second == first
        assert os.fstat(fd).st_ino != os.stat(second).st_ino  # a new file took the name
        assert os.fstat(fd).st_nlink == 0 and os.pread(fd, 1 << 20, 0) == before
    finally:
        os.close(fd)
    assert _leftovers(out) == []
    assert mn.LIBRARY.open(second).rc_motor_layout()


def test_failed_compile_leaves_the_old_library_and_no_partial_file(tmp_path):
    lib = _motor_library(tmp_path)
    out = tmp_path / "out"
    good = lib.compile_into(out)
    ino, data = os.stat(good).st_ino, good.read_bytes()
    with pytest.raises(RuntimeError, match="failed"):
        lib.compile_into(out, cc="false")
    broken = native.Library("railcart_motor", lib.source_dir, mn.SOURCES, compile=mn.COMPILE)
    text = (lib.source_dir / "motor.c").read_text()
    (lib.source_dir / "motor.c").write_text(text + "\nthis is not C;\n")
    with pytest.raises(RuntimeError, match="error"):
        broken.compile_into(out)
    (lib.source_dir / "motor.c").write_text(text)
    assert os.stat(good).st_ino == ino and good.read_bytes() == data
    assert _leftovers(out) == [] and [p.name for p in out.iterdir()] == [good.name]


@pytest.mark.slow  # compiles a library
def test_concurrent_compiles_into_one_folder_all_succeed(tmp_path):
    lib = _motor_library(tmp_path)
    out = tmp_path / "out"
    results, errors = [], []

    def build():
        try:
            results.append(lib.compile_into(out))
        except Exception as exc:  # noqa: BLE001
            errors.append(exc)

    threads = [threading.Thread(target=build) for _ in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not errors and len(set(results)) == 1
    assert _leftovers(out) == []
    assert mn.LIBRARY.open(results[0]).rc_motor_layout()


# ---- the native plan ----------------------------------------------------------------------
def test_plan_header_is_generated_from_railcart_runtime_plan():
    """runtime/plan.h is what `python -m railcart.runtime.plan` writes (the wrapper includes it)."""
    from railcart.runtime import plan

    assert all(h.current() for h in plan.HEADERS)
