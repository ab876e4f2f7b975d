"""Tests of ``marl_land.bench`` (this folder mirrors the package)."""
