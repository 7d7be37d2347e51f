"""What ships inside every FMU: the base slave, the native plan, the loader.

    slave            the base slave: variables, validation, status channel, FMU state
    plan             the native hot path's plan (struct rc_plan), generated into plan.h
    loader           how an FMU's Python code enters the host's interpreter
    status           FMI 2.0 statuses (fmi2Status)
    register_python  records the Python that railcart FMUs use in hosts without their own

Bundled by ``railcart build`` as ``railcart_<tag>.runtime`` beside the physics
the model needs; imports only ``railcart.physics`` and the standard library.
"""
