"""Building and export: the FMUs, their C envelopes, the SSP, what an FMU needs where it runs.

    builder       builds the FMUs with pythonfmu and completes what it leaves out
    shim          compiles the pythonfmu envelope (wrapper.c, with fmi2_common.c)
    standalone    the FMUs in C with no Python, for linux64, win64, aarch64-linux
    ctable        the variable table of an FMU in C, for both builds' configuration headers
    units         units as FMI 2.0 BaseUnit exponents, factors, DisplayUnits
    docs          an FMU's documentation/index.html and requirements.txt
    ssp           the cart system as an SSP archive and an OSP system structure
    check         what an FMU needs where it runs and what this machine has (railcart check-fmu)
    check_probe   the probe that check runs in the interpreter that would run an FMU

C: fmi2_common.c (the FMI plumbing both builds share: state machine, logging, checks, get/set,
FMU state frame), fmi2_unsupported.c, wrapper.c with pythonfmu_load.c and pythonfmu_location.c
(the pythonfmu envelope), standalone.c with standalone_state.c (the standalone adapter).
"""
