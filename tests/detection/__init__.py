"""Tests of ``marl_land.detection`` (this folder mirrors the package)."""
