"""One module per workload of the speed comparison (see :mod:`fem_band.bench.ratios`)."""
