"""What a person reads: the figures, the film, the jobs behind the CLI.

    plots      the demo's and the verification's figures (matplotlib)
    plotting   any signals of a result against time, one axis per unit (railcart plot)
    animation  the motion to scale: rail, cart, rope, payload (railcart animate)
    jobs       demo, simulate, verify and error sweep as the CLI runs them
"""
