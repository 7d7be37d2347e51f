"""documentation/index.html of an FMU: the model's readme and its interface table."""

from __future__ import annotations

import html

_CSS = """body{font-family:sans-serif;max-width:60em;margin:2em auto;line-height:1.4}
table{border-collapse:collapse;font-size:90%}td,th{border:1px solid #bbb;padding:2px 6px;
text-align:left;vertical-align:top}th{background:#eee}code,pre{background:#f6f6f6}"""


def _markdown(text: str) -> str:
    try:
        import markdown
    except ImportError:  # pragma: no cover - markdown is a declared dependency
        return f"<pre>{html.escape(text)}</pre>"
    return markdown.markdown(text, extensions=["tables", "fenced_code"])


def interface_table(cls) -> str:
    notes = getattr(cls, "NOTES", {})
    rows = []
    for v in cls.VARIABLES:
        cells = [v.name, v.causality, v.type, v.unit or "", "" if v.start is None else str(v.start),
                 "" if v.min is None else repr(v.min), "" if v.max is None else repr(v.max),
                 v.description, notes.get(v.name, "")]
        rows.append("<tr>" + "".join(f"<td>{html.escape(c)}</td>" for c in cells) + "</tr>")
    head = "".join(f"<th>{h}</th>" for h in
                   ("name", "causality", "type", "unit", "start", "min", "max", "description", "why"))
    return f"<table><tr>{head}</tr>{''.join(rows)}</table>"


def model_html(spec, cls) -> str:
    readme = spec.folder / "readme.md"
    body = _markdown(readme.read_text()) if readme.exists() else ""
    return (f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>{spec.name}</title>"
            f"<style>{_CSS}</style></head><body>{body}"
            f"<h2>Interface of {spec.name}.fmu</h2>{interface_table(cls)}</body></html>")
