"""Tests of ``marl_land.perception`` (this folder mirrors the package)."""
