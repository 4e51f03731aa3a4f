"""Numpy oracles: the suite's per-step arithmetic in the paper's notation, for the tests."""
