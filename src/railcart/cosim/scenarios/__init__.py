"""the scenario as data."""
