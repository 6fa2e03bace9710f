"""Experiments run from Python, one module each, each a command:

- :mod:`hwirl.experiments.highway_env_drivers`: learn highway-env's drivers from their
  logs and drive highway-env with what was learned
  (``python -m hwirl.experiments.highway_env_drivers --out DIR``).
"""
