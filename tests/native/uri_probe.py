"""Instantiate an FMU with a given fmuResourceLocation, as a host would pass it (run in a subprocess).

usage: python uri_probe.py <FMU> <folder to extract into> <form>
form: a name of FORMS (built from the extraction folder) or "raw:<location>" (passed as is).
Prints "INSTANTIATED" or "NULL", then "LOG <status> <message>" lines, then, if instantiated, the
result of a short simulation ("STEPPED <value>"), and "ALIVE" at the end.
"""

import pathlib
import sys
import urllib.parse
import zipfile

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1]))  # tests/: the harness in conftest
from conftest import Log  # noqa: E402
from fmpy import read_model_description  # noqa: E402
from fmpy.fmi2 import FMU2Slave, fmi2CoSimulation  # noqa: E402


def forms(folder: pathlib.Path) -> dict[str, str]:
    res = str(folder / "resources")
    quoted = urllib.parse.quote(res)  # percent-encoded UTF-8, as fmpy (pathlib.as_uri) writes it
    return {
        "file3": "file://" + quoted,                 # file:///p
        "file1": "file:" + quoted,                   # file:/p (RFC 8089)
        "localhost": "file://localhost" + quoted,
        "upper": "FILE://LOCALHOST" + quoted,
        "raw_utf8": "file://" + res,                 # not encoded: the bytes of the path
        "trailing": "file://" + quoted + "/",
        "plain": res,                                # an absolute path, not a URI
        "every_byte": "file://" + "".join("/" if b == 47 else f"%{b:02X}" for b in res.encode()),
        "top": "file://" + urllib.parse.quote(str(folder)),  # the FMU's top folder, not resources
        "missing": "file://" + urllib.parse.quote(res + "_gone"),
        "otherhost": "file://example.com" + quoted,
        "relative": "file:resources",
        "http": "http://localhost" + quoted,
        "garbage": "not a location",
        "empty": "",
        "bad_escape": "file://" + quoted + "%zz",
        "nul": "file://" + quoted + "%00x",
        "not_utf8": "file://" + quoted + "/%FF",
        "query": "file://" + quoted + "?x=1",
    }


def main() -> None:
    fmu, where, form = pathlib.Path(sys.argv[1]), pathlib.Path(sys.argv[2]), sys.argv[3]
    where.mkdir(parents=True, exist_ok=True)
    with zipfile.ZipFile(fmu) as z:
        z.extractall(where)
    md = read_model_description(str(fmu))
    loc = form[4:] if form.startswith("raw:") else forms(where)[form]
    log = Log()
    s = FMU2Slave(guid=md.guid, unzipDirectory=str(where), modelIdentifier=md.coSimulation.modelIdentifier,
                  instanceName="probe")
    s.callbacks = log.callbacks
    location = loc.encode("utf-8", "surrogateescape")
    c = s.fmi2Instantiate(b"probe", fmi2CoSimulation, md.guid.encode(), location, log.callbacks, 0, 0)
    print("INSTANTIATED" if c else "NULL")
    for status, _, message in log.records:
        print("LOG", status, message.replace("\n", " | "))
    if c:
        s.component = c
        s.setupExperiment(startTime=0.0)
        s.enterInitializationMode()
        s.exitInitializationMode()
        for k in range(5):
            s.doStep(k * 0.01, 0.01)
        out = next(v for v in md.modelVariables if v.causality == "output" and v.type == "Real")
        print("STEPPED", s.getReal([out.valueReference])[0])
        s.terminate()
        s.freeInstance()
    print("ALIVE")


if __name__ == "__main__":
    main()
