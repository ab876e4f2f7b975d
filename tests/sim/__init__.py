"""Tests of ``marl_land.sim`` (this folder mirrors the package)."""
