"""The judges of a run: the monolithic reference, the error sweep, the verification.

    reference  the same scenario in one integration (railcart.physics.run.Continuous)
    error      co-simulation error: master against reference, sweep over the step
    verify     the paper's verification against the classical 2-DOF model (Eq. 13)
"""
