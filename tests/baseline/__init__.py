"""Tests of ``marl_land.baseline`` (this folder mirrors the package)."""
