"""Markdown tables printed from the code, so the docs cannot drift from it.

``python -m railcart.docgen`` rewrites the generated parts of docs/errata.md,
docs/parameters.md, docs/interface.md and README.md (between the BEGIN/END
GENERATED markers).
"""

from __future__ import annotations

import re
from pathlib import Path

BEGIN, END = "<!-- BEGIN GENERATED -->", "<!-- END GENERATED -->"


def errata_markdown() -> str:
    from .physics.derivation import ERRATA

    lines = ["| # | where | printed | follows from the Lagrangian | why |", "|---|---|---|---|---|"]
    for i, e in enumerate(ERRATA, start=1):
        cells = [str(i), e.where, f"`{e.printed}`", f"`{e.correct}`", e.why]
        lines.append("| " + " | ".join(c.replace("|", "\\|") for c in cells) + " |")
    return "\n".join(lines)


def parameters_markdown() -> str:
    from .physics.parameters import ALL, NUMERICS

    lines = ["| name | default | unit | meaning | why this value | valid |", "|---|---|---|---|---|---|"]
    for p in ALL + NUMERICS:
        lines.append(f"| `{p.name}` | {p.default:g} | {p.unit} | {p.description} | {p.why} | "
                     f"{p.range_text()} |")
    return "\n".join(lines)


def model_class(root: Path, model: str):
    """The slave class of fmu_src/<model>/<model>.py (its VARIABLES are the FMU's interface)."""
    import importlib.util

    path = root / "fmu_src" / model / f"{model}.py"
    spec = importlib.util.spec_from_file_location(f"_railcart_doc_{model}", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return getattr(mod, model)


def _cell(x) -> str:
    return "" if x is None else str(x).replace("|", "\\|")


def variables_markdown(cls, causalities=("input", "output"), full=False) -> str:
    """Markdown table of the variables of a slave class with the given causalities."""
    head = ["name", "causality", "type", "unit", "description"]
    if full:
        head[4:4] = ["start", "min", "max"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for v in cls.VARIABLES:
        if v.causality not in causalities:
            continue
        unit = v.unit or ("1" if v.type == "Real" else "")
        if getattr(v, "display_unit", None):  # the DisplayUnit a tool shows it in
            unit += f" (shown in {v.display_unit})"
        cells = [f"`{v.name}`", v.causality, v.type, unit]
        if full:
            cells += ["" if v.start is None else repr(v.start), "" if v.min is None else repr(v.min),
                      "" if v.max is None else repr(v.max)]
        cells.append(v.description)
        lines.append("| " + " | ".join(_cell(c) for c in cells) + " |")
    return "\n".join(lines)


def interface_markdown(root: Path, full: bool) -> str:
    parts = []
    for model in ("RailCart", "MotorCharacteristic"):
        cls = model_class(root, model)
        causalities = ("parameter", "input", "output") if full else ("input", "output")
        title = f"`{model}.fmu`" + (" (all variables)" if full else ": inputs and outputs")
        parts.append(f"{'###' if not full else '##'} {title}\n\n{variables_markdown(cls, causalities, full)}")
    return "\n\n".join(parts)


def fill(path: Path, table: str) -> str:
    """Text of path with the generated block replaced by table."""
    text = path.read_text()
    pattern = re.compile(re.escape(BEGIN) + ".*?" + re.escape(END), re.S)
    if not pattern.search(text):
        raise ValueError(f"{path}: no {BEGIN} ... {END} block")
    return pattern.sub(lambda m: f"{BEGIN}\n{table}\n{END}", text)


def targets(root: Path) -> dict[Path, str]:
    return {root / "docs" / "errata.md": errata_markdown(),
            root / "docs" / "parameters.md": parameters_markdown(),
            root / "docs" / "interface.md": interface_markdown(root, full=True),
            root / "README.md": interface_markdown(root, full=False)}


def main() -> None:
    root = Path(__file__).resolve().parents[2]
    for path, table in targets(root).items():
        path.write_text(fill(path, table))
        print(f"wrote {path}")


if __name__ == "__main__":
    main()
