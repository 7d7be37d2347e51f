"""Where things are: the checkout or the installed package's data, the build and output folders.

Two ways to have railcart:

- a **checkout** (``pip install -e .``, or ``PYTHONPATH=<checkout>/src``): the package is
  ``<checkout>/src/railcart`` and the data are the checkout's own top-level folders
  ``fmu_src/`` and ``examples/``; FMUs are built into ``<checkout>/build``;
- an **installed package** (``pip install .`` or a wheel): the same folders ship inside the
  package as ``railcart/fmu_src`` and ``railcart/examples`` (pyproject.toml maps the
  top-level folders there: one copy in the repository), read through importlib.resources;
  FMUs are built into ``./build`` of the current directory.

Results go to ``./out`` of the current directory in both cases. Standard library only
(``railcart --help`` and ``--version`` load nothing else).
"""

from __future__ import annotations

import importlib.resources
from pathlib import Path

#: the folder of the railcart package (<checkout>/src/railcart, or site-packages/railcart)
PACKAGE_DIR = Path(__file__).resolve().parent


def checkout() -> Path | None:
    """The source checkout this package is imported from, or None for an installed package.

    A checkout: the package lies in ``<root>/src/railcart`` and ``<root>`` holds
    ``pyproject.toml`` and ``fmu_src/``.
    """
    root = PACKAGE_DIR.parents[1]
    if PACKAGE_DIR.parent.name == "src" and (root / "pyproject.toml").is_file() and \
            (root / "fmu_src").is_dir():
        return root
    return None


def data_root() -> Path:
    """The folder that holds ``fmu_src/`` and ``examples/``: the checkout, else the installed
    package (importlib.resources)."""
    root = checkout()
    if root is not None:
        return root
    res = importlib.resources.files("railcart")
    if not isinstance(res, Path) or not (res / "fmu_src").is_dir():
        raise FileNotFoundError(
            f"railcart's data (fmu_src/, examples/) not found in {res}: install railcart into a "
            "folder (pip install railcart-*.whl, or pip install . in the checkout), not as a zip")
    return res


def installed() -> bool:
    """True when the data come from an installed package, not a checkout."""
    return checkout() is None


def fmu_src() -> Path:
    """The model folders, one per FMU (``fmu_src/<Model>/<Model>.py`` and its readme)."""
    return data_root() / "fmu_src"


def examples() -> Path:
    """``examples/``: scenarios, studies, recorded inputs."""
    return data_root() / "examples"


def scenario_folder() -> Path:
    """The shipped scenario files (``examples/scenarios/*.toml``)."""
    return examples() / "scenarios"


def study_folder() -> Path:
    """The shipped studies (``examples/studies/``)."""
    return examples() / "studies"


def inputs_folder() -> Path:
    """Recorded inputs for ``fmpy simulate`` (``examples/inputs/``)."""
    return examples() / "inputs"


def build_dir() -> Path:
    """Where ``railcart build`` and ``demo`` put the FMUs by default: ``build/`` of the checkout,
    else of the current directory."""
    return (checkout() or Path.cwd()) / "build"


def output_dir() -> Path:
    """Where results go by default: ``out/`` of the current directory (the commands' ``out``)."""
    return Path.cwd() / "out"


def describe() -> str:
    """One line: where the package and its data are (for ``railcart --version``)."""
    root = checkout()
    if root is not None:
        return f"checkout {root}"
    return f"installed package {PACKAGE_DIR}"
