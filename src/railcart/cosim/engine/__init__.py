"""the co-simulation engine: FMU instances, the master and its C stream."""
