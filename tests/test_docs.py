"""The generated parts of the docs match the code they are printed from."""

from pathlib import Path

from railcart import docgen

ROOT = Path(__file__).resolve().parents[1]


def test_generated_doc_tables_are_up_to_date():
    for path, table in docgen.targets(ROOT).items():
        assert path.read_text() == docgen.fill(path, table), f"run: python -m railcart.docgen ({path})"
