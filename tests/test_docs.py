"""The generated parts of the docs match the code they are printed from; CI runs the README's test command."""

import re
from pathlib import Path

from railcart import docgen

ROOT = Path(__file__).resolve().parents[1]


def test_generated_doc_tables_are_up_to_date():
    for path, table in docgen.targets(ROOT).items():
        assert path.read_text() == docgen.fill(path, table), f"run: python -m railcart.docgen ({path})"


def apt_installs(text: str) -> list[list[str]]:
    """The packages of each ``apt-get install`` in text, in order (options left out)."""
    return [[w for w in m.group(1).split() if not w.startswith("-")]
            for m in re.finditer(r"apt-get install([^&\n]*)", text)]


def test_ci_installs_what_the_readme_test_command_installs():
    """.ci/run runs README's second command ("Set up and pass the tests"): the same apt packages, in
    the same order, and the same checks (toolchains for win64 and aarch64-linux included)."""
    readme = (ROOT / "README.md").read_text()
    (command,) = [line.strip() for line in readme.splitlines() if 'pip install -e ".[test]"' in line]
    ci = (ROOT / ".ci" / "run").read_text()
    assert apt_installs(command) == apt_installs(ci) and len(apt_installs(ci)) == 1
    for package in ("gcc-mingw-w64-x86-64", "wine64", "qemu-user-static", "gcc-aarch64-linux-gnu"):
        assert package in apt_installs(ci)[0]
    for step in ('pip install -q -e ".[test]"', "ruff check .", "python -m pytest -n auto"):
        assert step.replace(" -q", "") in command and step in ci
