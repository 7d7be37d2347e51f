"""the judges of a run: the monolithic reference, the error sweep, the verification."""
