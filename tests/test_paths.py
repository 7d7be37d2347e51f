"""railcart.paths: one home for where things are; the packaging that ships the data (pyproject.toml)."""

import ast
import re
import tomllib
from pathlib import Path

import pytest

from railcart import cli, paths
from railcart.cosim.engine import fmus
from railcart.cosim.scenarios import scenario
from railcart.fmi import builder

ROOT = Path(__file__).resolve().parents[1]
DATA_PACKAGES = {"railcart.fmu_src": "fmu_src", "railcart.examples": "examples"}


def test_a_checkout_uses_its_own_top_level_folders():
    assert paths.checkout() == ROOT and not paths.installed()
    assert paths.fmu_src() == ROOT / "fmu_src"
    assert paths.scenario_folder() == ROOT / "examples" / "scenarios"
    assert paths.study_folder() == ROOT / "examples" / "studies"
    assert paths.inputs_folder() == ROOT / "examples" / "inputs"
    assert paths.build_dir() == ROOT / "build"
    assert paths.output_dir() == Path.cwd() / "out"


def test_builder_master_and_scenarios_ask_paths():
    assert [m.name for m in builder.models()] == sorted(
        d.name for d in (ROOT / "fmu_src").iterdir() if (d / f"{d.name}.py").is_file())
    assert all(m.folder.parent == paths.fmu_src() for m in builder.models())
    assert fmus.default_dir() == paths.build_dir()
    assert scenario.scenario_folder() == paths.scenario_folder()
    assert scenario.find("full_cycle") == paths.scenario_folder() / "full_cycle.toml"
    assert builder.repo_root() == ROOT


def test_cosim_does_not_import_the_builder_to_find_the_checkout():
    for path in (ROOT / "src" / "railcart" / "cosim").glob("*.py"):
        assert "repo_root" not in path.read_text(), path


def test_an_installed_package_without_its_data_says_so(monkeypatch):
    """Installed mode (no checkout): the data come from the package, here src/railcart, which has no
    fmu_src/ of its own, so the error names what is missing; the build folder is ./build."""
    monkeypatch.setattr(paths, "checkout", lambda: None)
    assert paths.installed()
    assert paths.build_dir() == Path.cwd() / "build"
    with pytest.raises(FileNotFoundError, match="fmu_src/, examples/"):
        paths.scenario_folder()


def test_pyproject_lists_every_package_and_maps_the_data():
    """The package list cannot be discovered (the data folders are mapped), so it is checked here."""
    cfg = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    listed = set(cfg["packages"])
    src = ROOT / "src"
    code = {".".join(f.parent.relative_to(src).parts) for f in (src / "railcart").rglob("__init__.py")}
    assert listed == code | set(DATA_PACKAGES), "update [tool.setuptools] packages in pyproject.toml"
    assert cfg["package-dir"] == {"": "src", **DATA_PACKAGES}
    for folder in DATA_PACKAGES.values():
        assert (ROOT / folder).is_dir()


def test_package_data_covers_the_sources_the_builder_reads():
    """Every non-Python file a bundled module needs (builder.DATA_FILES) and the wrapper's sources
    match a package-data pattern; every model file and scenario does too."""
    data = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["package-data"]

    def shipped(package: str, rel: str) -> bool:  # setuptools' globs: * stays inside a folder
        rx = [re.escape(p).replace(r"\*\*/", "(?:.*/)?").replace(r"\*", "[^/]*")
              for p in data.get(package, [])]
        return any(re.fullmatch(r, rel) for r in rx)

    from railcart.fmi import standalone

    needed = {f for files in builder.DATA_FILES.values() for f in files} | {"fmi/wrapper.c", "runtime/plan.h"}
    needed |= {"fmi/standalone.c", "fmi/fmi2_common.c"} | {f"physics/{rel}" for rel in
                                                           sum(standalone.CORES.values(), ())}
    for rel in sorted(needed):
        assert shipped("railcart", rel), rel
    for f in (ROOT / "fmu_src").glob("*/*"):
        if f.is_file() and f.suffix in (".py", ".md", ".c"):
            assert shipped("railcart.fmu_src", f.relative_to(ROOT / "fmu_src").as_posix()), f
    for f in (ROOT / "examples").rglob("*"):
        if f.is_file() and "__pycache__" not in f.parts:
            assert shipped("railcart.examples", f.relative_to(ROOT / "examples").as_posix()), f


def test_version_names_the_checkout(capsys):
    with pytest.raises(SystemExit) as exc:
        cli.main(["--version"])
    assert exc.value.code == 0
    out = capsys.readouterr().out
    assert out.startswith("railcart ") and f"checkout {ROOT}" in out


def test_paths_imports_only_the_standard_library():
    tree = ast.parse((ROOT / "src" / "railcart" / "paths.py").read_text())
    names = {a.name.split(".")[0] for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names}
    names |= {n.module.split(".")[0] for n in ast.walk(tree) if isinstance(n, ast.ImportFrom) and n.module}
    assert names <= {"__future__", "importlib", "pathlib"}, names
