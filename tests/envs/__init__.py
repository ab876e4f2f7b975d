"""Tests of ``marl_land.envs`` (this folder mirrors the package)."""
