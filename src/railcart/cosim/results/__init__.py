"""a run's results: the table, its files, its figures."""
