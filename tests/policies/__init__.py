"""Tests of ``marl_land.policies`` (this folder mirrors the package)."""
