"""Tests of ``marl_land.runner`` (this folder mirrors the package)."""
