"""Shared fixtures: the FMUs are built once per test session, as a user builds them."""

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
