"""Driving runs: one run (runner), a sweep of runs (sweep: local pool, Dask, MPI), single-ball jump runs (jump)."""
