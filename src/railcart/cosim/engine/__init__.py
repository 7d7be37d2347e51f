"""The co-simulation engine: the FMU instances, the master and its C stream.

    fmus       fmpy FMU2Slave instances with the FMU log captured; built when needed
    needs      what an exchange reads besides the connections (conditions, override)
    program    one communication step as ops (Program), their Python interpreter
    stretch    the ops built from the master: the plain stretches and the general exchange
    cstream    the C interpreter of the same programs (stream_c/stream.c, stream_c/layout.h)
    master     the master: Gauss-Seidel / Jacobi, fixed step, the loop of run()
    stability  stability limit of the explicit motor coupling (communication step)
    watch      what a run reports and checks between its steps: progress, the wall-clock limit
"""
