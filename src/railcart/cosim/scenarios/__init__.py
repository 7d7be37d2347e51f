"""The scenario as data: what a run is asked to do, before anything runs.

    scenario   TOML scenario files -> Scenario (ScenarioError names file, key, value)
    tomlfile   reading railcart's TOML files: the file, its table, checks of its keys
    address    the one way to name a scenario value (--set, study and optimization files, SSP)
    settings   --set items and the run options applied to a Scenario
    schedule   entries that fire at a time or on a condition, and the settings they switch
    signals    the system's signals by name: units and descriptions
    ssp_input  an SSP (.ssp, .ssd, .ssv) read as a scenario with its FMUs
"""
