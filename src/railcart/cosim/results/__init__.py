"""A run's results: the recorded table, its files, its summary figures.

    result     the table a run returns (Result), read back from a file (read)
    recorder   what a run records: the master's columns, units, the rows it keeps (Recorder, Rows)
    formats    result files: CSV, MAT (Modelica/Dymola), MATLAB, Parquet, fmpy's CSV
    report     summary figures of a run (peak coupling torque, swing, speeds, stop, brake)
"""
