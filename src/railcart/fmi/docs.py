"""documentation/index.html of an FMU: the model's readme, where the FMU runs, its interface table.

"Where this FMU runs" is also written as ``<meta name="railcart:KEY" content="...">`` in the
page's head (``TARGET_KEYS``): ``railcart check-fmu`` (``railcart.fmi.check``) reads it there.
"""

from __future__ import annotations

import html
import platform
import sysconfig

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


#: resources/requirements.txt of an FMU, by model (others: DEFAULT_REQUIREMENTS)
REQUIREMENTS = {
    "RailCart": "numpy>=1.24\nscipy>=1.10  # only for solver = 1..4 and without a C compiler\n",
}
DEFAULT_REQUIREMENTS = "numpy>=1.24\n"


def model_requirements(model: str) -> str:
    """resources/requirements.txt of the model's FMU: the packages its Python code imports."""
    return REQUIREMENTS.get(model, DEFAULT_REQUIREMENTS)


#: what the target needs, as meta tags of documentation/index.html (railcart.fmi.check reads them)
TARGET_KEYS = ("platform", "python", "python-min", "python-tested", "build-python", "build-libc", "libpython",
               "requirements")


def target(model: str, requirements: str | None = None) -> dict[str, str]:
    """What an FMU built by this interpreter needs where it runs (TARGET_KEYS).

    python: the minor version (3.11) of the building CPython: the native wrapper's runtime file
    (python-3.11.conf) and libpython soname (as ``railcart.fmi.shim`` compiles it in) are named
    after it; python-min, python-tested: the CPythons the FMU's code runs on, the oldest and the
    minors railcart's tests run it under (``railcart.runtime.loader``, space-separated);
    requirements: resources/requirements.txt.
    """
    from ..runtime import loader
    from ..runtime.register_python import libpython

    if requirements is None:
        requirements = model_requirements(model)
    libc = " ".join(platform.libc_ver()).strip() or "unknown libc"
    return {"platform": "linux64", "python": sysconfig.get_python_version(),
            "python-min": loader.minor_text(loader.PYTHON_MIN),
            "python-tested": " ".join(loader.minor_text(v) for v in loader.PYTHON_TESTED),
            "build-python": f"{platform.python_implementation()} {platform.python_version()}",
            "build-libc": libc, "libpython": libpython()[1], "requirements": requirements.strip()}


def target_html(model: str, t: dict[str, str]) -> str:
    """The section "Where this FMU runs": platform, Python, packages, how to prepare a machine."""
    e = html.escape
    py, so = e(t["python"]), e(t["libpython"])
    low, tested = e(t["python-min"]), e(", ".join(t["python-tested"].split()))
    req = [line.strip() for line in t["requirements"].splitlines() if line.strip()]
    items = "".join(f"<li><code>{e(line.split('#')[0].strip())}</code>"
                    + (f": {e(line.split('#', 1)[1].strip())}" if "#" in line else "") + "</li>"
                    for line in req)
    fmu = f"{e(model)}.fmu"
    return f"""<h2>Where this FMU runs</h2>
<ul>
<li><b>Platform: {e(t["platform"])} only</b> (Linux on x86-64 with glibc): <code>binaries/linux64</code> holds
railcart's native wrapper and pythonfmu's library (which needs libstdc++), <code>resources</code> the model's
compiled code; there are no Windows or macOS binaries. They were built on {e(t["build-libc"])} and may need
that glibc (and the libstdc++ of that system): an older one refuses to load them, which
<code>railcart check-fmu</code> reports.</li>
<li><b>Python: CPython {low} or newer</b>; tested with CPython {tested}, which give the same results bit for
bit (built with {e(t["build-python"])}). The model is Python code run by an interpreter in the host's process.
An older Python is refused: fmi2Instantiate returns NULL and the log says why. A newer one than tested runs
with a warning at each instantiation.</li>
<li><b>Packages</b> in that interpreter (<code>resources/requirements.txt</code>):<ul>{items}</ul></li>
<li><b>Python hosts</b> (fmpy, libcosimpy, a Python script): the host's own interpreter runs the FMU, so it
must be such a CPython with these packages.</li>
<li><b>Native hosts</b> (ecos, C++ simulators): the wrapper loads a libpython. It takes the one named in the
user's runtime file <code>~/.config/railcart/python-{py}.conf</code> (<code>$XDG_CONFIG_HOME/railcart/</code>
if that is set; named after the build's Python {py}), which may be of any of these CPythons and which
<code>resources/register_python.py</code> (or <code>railcart register-python</code>) writes only when asked;
else <code>{so}</code> from the library search path. Files another user could write are not used. Without a
usable Python, fmi2Instantiate returns NULL and the log says what is missing.</li>
</ul>
<h3>Preparing another Linux machine</h3>
<pre>
# a CPython {low} or newer with its shared libpython (here Debian/Ubuntu's {py}; the last package only
# for native hosts)
sudo apt-get install python{py} python{py}-venv libpython{py}
python{py} -m venv ~/railcart-fmu
# the FMU's requirements, with pythonfmu's deploy (it pip-installs resources/requirements.txt) ...
~/railcart-fmu/bin/pip install pythonfmu==0.7.0
~/railcart-fmu/bin/python -m pythonfmu deploy -f {fmu}
# ... or with pip directly
unzip -p {fmu} resources/requirements.txt &gt; requirements.txt
~/railcart-fmu/bin/pip install -r requirements.txt
# native hosts only: name this environment as the Python of railcart FMUs (once per user and machine;
# writes ~/.config/railcart/python-{py}.conf)
unzip -q {fmu} -d {e(model)}
~/railcart-fmu/bin/python {e(model)}/resources/register_python.py
# what is present and what is missing, on this machine (railcart installed anywhere)
railcart check-fmu {fmu} --python ~/railcart-fmu/bin/python
</pre>"""


def model_html(spec, cls, target_info: dict[str, str] | None = None, where: str | None = None) -> str:
    """The whole page; target_info: ``target(spec.name)`` unless given; where: the section "Where
    this FMU runs" of another build (the standalone FMU's, without the pythonfmu meta data)."""
    readme = spec.folder / "readme.md"
    body = _markdown(readme.read_text()) if readme.exists() else ""
    meta = ""
    if where is None:
        t = target_info or target(spec.name)
        meta = "".join(f"<meta name='railcart:{k}' content='{html.escape(t[k], quote=True)}'>"
                       for k in TARGET_KEYS)
        where = target_html(spec.name, t)
    return (f"<!DOCTYPE html><html><head><meta charset='utf-8'>{meta}<title>{spec.name}</title>"
            f"<style>{_CSS}</style></head><body>{body}{where}"
            f"<h2>Interface of {spec.name}.fmu</h2>{interface_table(cls)}</body></html>")
