"""railcart check-fmu: what an FMU needs where it runs and what this machine has (railcart.fmi.check)."""

NAME = "check-fmu"


def add(sub) -> None:
    c = sub.add_parser(NAME, help="tell what an FMU needs on this machine and what is present or missing "
                                  "(platform, Python, numpy/scipy, libraries, native-host runtime)")
    c.add_argument("fmu", nargs="+", metavar="FILE", help="FMU file(s)")
    c.add_argument("--python", help="interpreter of the Python host to check (default: the one running "
                                    "railcart)")
    c.add_argument("--host", choices=("python", "native", "both"), default="both",
                   help="check for Python hosts (fmpy, ...), native hosts (ecos, ...) or both (default)")


def run(args) -> int:
    from railcart.fmi import check

    hosts = ("python", "native") if args.host == "both" else (args.host,)
    ok = True
    for k, fmu in enumerate(args.fmu):
        report = check.check(fmu, python=args.python, hosts=hosts)
        print(("\n" if k else "") + report.text())
        ok = ok and report.ok
    return 0 if ok else 1
