"""Markdown tables printed from the code, so the docs cannot drift from it.

``python -m railcart.docgen`` rewrites the generated parts of docs/errata.md
and docs/parameters.md (between the BEGIN/END GENERATED markers).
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
    from .physics.parameters import ALL

    lines = ["| name | default | unit | meaning | why this value | valid |", "|---|---|---|---|---|---|"]
    for p in ALL:
        valid = ""
        if p.min is not None:
            valid = f"{'>=' if p.min_inclusive else '>'} {p.min:g}"
        lines.append(f"| `{p.name}` | {p.default:g} | {p.unit} | {p.description} | {p.why} | {valid} |")
    return "\n".join(lines)


def fill(path: Path, table: str) -> str:
    """Text of path with the generated block replaced by table."""
    text = path.read_text()
    pattern = re.compile(re.escape(BEGIN) + ".*?" + re.escape(END), re.S)
    if not pattern.search(text):
        raise ValueError(f"{path}: no {BEGIN} ... {END} block")
    return pattern.sub(lambda m: f"{BEGIN}\n{table}\n{END}", text)


def targets(root: Path) -> dict[Path, str]:
    return {root / "docs" / "errata.md": errata_markdown(),
            root / "docs" / "parameters.md": parameters_markdown()}


def main() -> None:
    root = Path(__file__).resolve().parents[2]
    for path, table in targets(root).items():
        path.write_text(fill(path, table))
        print(f"wrote {path}")


if __name__ == "__main__":
    main()
