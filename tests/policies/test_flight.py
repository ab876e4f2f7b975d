"""Flight helpers shared by the landers (``marl_land.policies.flight``)."""

from __future__ import annotations

import math

import pytest

from marl_land.policies.lander import board_heading


def test_board_heading_faces_the_tags(spec):
    assert board_heading(spec.tag_map) == pytest.approx(math.pi / 2)  # the board is at +y
