"""The cart model: the paper's Lagrangian and everything computed from it. Knows nothing of FMI.

    symbols       the symbols in the paper's notation
    derivation    the equations of motion from T, U, Phi (sympy): the single source of truth
    generated     the right-hand side printed from it in Python (cart_c/generated.c: in C)
    paper         the paper's equations as printed, typos included (docs/errata.md)
    parameters    parameters: names, SI units, defaults, ranges and their reasons
    cart          the model at run time: state derivatives with stick-slip friction; its inputs
    integrate     one communication step: the scipy reference integrators, friction events
    run           the cart in-process without FMI (simulate; Continuous, the reference's integrator)
    contract      how a structure C shares with Python is declared once and its header generated
    layout        the compiled stepper's arrays and codes (cart_c/layout.h, checks.h)
    native        native libraries: one loader (Library) with the trust rule, build, cache, load
    compiled      the compiled stepper (cart_c/: RODAS4 in C), one ctypes call a step
    motor         motor characteristics, reduced to the driven shaft
    motor_layout  what motor_c/ takes from motor.py (motor_c/params.h)
    motor_native  the motor characteristic in C (motor_c/), its contract (motor_c/layout.h)
    vfd           the frequency converter (speed loop, V/f), interpreting motor_c/vfd.c
    shaping       input shapers ZV, ZVD, EI: design and residual-vibration theory
"""
