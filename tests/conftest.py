"""Shared fixtures: the FMUs are built once per test session, as a user builds them."""

import importlib.util
import os
import stat
import subprocess
from pathlib import Path

import pytest

from railcart.fmi import builder


@pytest.fixture(scope="session")
def fmu_dir(tmp_path_factory) -> Path:
    """Folder with every FMU of fmu_src/ freshly built by the project's builder."""
    dest = tmp_path_factory.mktemp("fmus")
    builder.build_all(dest, log=lambda *a: None)
    return dest


@pytest.fixture(scope="session")
def railcart_fmu(fmu_dir) -> Path:
    return fmu_dir / "RailCart.fmu"


# ---- hosts: present, or a failure that says what to install (never a skip) ----------------------
def require_module(name: str, install: str) -> None:
    if importlib.util.find_spec(name) is None:
        pytest.fail(f"{name} is not installed: {install}")


def ecos_binary() -> Path:
    """ecospy's ecos, made executable as CI does (pip installs it without the run bit)."""
    require_module("ecospy", "pip install ecospy (and apt-get install -y libtbb12)")
    import ecospy

    exe = Path(ecospy.__file__).parent / "binaries" / "ecos"
    if not exe.is_file():
        pytest.fail(f"ecospy has no bundled ecos binary at {exe}")
    for binary in (exe, exe.with_name("proxyfmu")):
        if binary.is_file() and not os.access(binary, os.X_OK):
            binary.chmod(binary.stat().st_mode | stat.S_IXUSR | stat.S_IXGRP | stat.S_IXOTH)
    ldd = subprocess.run(["ldd", str(exe)], capture_output=True, text=True).stdout
    missing = [line.split()[0] for line in ldd.splitlines() if "not found" in line]
    if missing:
        pytest.fail(f"ecos needs {', '.join(missing)}: apt-get update && apt-get install -y libtbb12")
    return exe
