"""Benchmarks: random pools from the catalog, and the runs that measure the scheduler."""
