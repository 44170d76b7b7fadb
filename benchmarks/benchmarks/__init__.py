"""expansion's timing suite (asv): what the developers track per commit, outside the package.

Run with ``make benchmarks`` (``asv run --python=same`` on this checkout's environment, then
``benchmarks/report.py`` writes docs/performance.md from the results). Each module is one area:
``per_step`` (SPAM's step against LAMMPS alone, in one process and as whole processes),
``throughput`` (the compiled kernels and the particle baselines), ``trajectory`` (the H5MD writer,
its flush, and the analysis path), ``cluster`` (Table I's quick rows on the process pool against a
Dask LocalCluster).
"""
