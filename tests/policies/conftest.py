"""Fixtures of the Level II policies' tests: the paper lab and a Level II spec hovering at its start."""

from __future__ import annotations

import dataclasses

import pytest

from marl_land.config import load_agent, load_world
from marl_land.policies.lander import LanderSpec
from marl_land.policies.registry import lander_spec
from tests.policies.scripted import DT, HOVER


@pytest.fixture(scope="module")
def world():
    return load_world("paper_lab")


@pytest.fixture(scope="module")
def spec(world) -> LanderSpec:
    # Level II already at its hover point: blank synthetic images give no PnP fix, so the position
    # estimate is the home point plus dead reckoning.
    return dataclasses.replace(lander_spec(load_agent("level2_paper_rule"), world, DT), home=HOVER)
