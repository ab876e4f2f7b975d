"""Tests of ``marl_land.tello`` (this folder mirrors the package)."""
