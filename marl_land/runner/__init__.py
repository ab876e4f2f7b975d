"""Experiments: episodes through the PettingZoo parallel API, metrics, reports, parallel backends.

``run_experiment`` (:mod:`marl_land.runner.run`) is what ``marl-land run`` calls. Episodes see the
environment only through ``parallel_env``: any PettingZoo-compatible policy plugs in.
"""
