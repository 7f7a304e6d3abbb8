"""Loaded for the whole suite (tests/ and notebooks/): the figure checks of
``tests/nbval_figures.py``."""

pytest_plugins = ["tests.nbval_figures"]
