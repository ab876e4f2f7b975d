"""Building policies from agent files (``marl_land.policies.registry``)."""

from __future__ import annotations

import subprocess
import sys

import pytest

from marl_land.config import load_agent, validate_params
from marl_land.policies.base import Policy
from marl_land.policies.lander import ORACLE_KEY
from marl_land.policies.no_avoidance import NoAvoidanceLander
from marl_land.policies.paper_lander import PaperLander, PaperLanderParams
from marl_land.policies.registry import build_policy
from marl_land.policies.tag_follower import TagFollower
from marl_land.policies.tracking_lander import TrackingLander
from tests.policies.scripted import (
    DT,
)


def test_build_policy_builds_every_shipped_agent(world):
    expected = {
        "level1_tag_follower": (TagFollower, ()),
        "level2_paper_rule": (PaperLander, ()),
        "level2_paper_oracle": (PaperLander, (ORACLE_KEY,)),
        "level2_tracking": (TrackingLander, ()),
        "level2_no_avoidance": (NoAvoidanceLander, ()),
    }
    for name, (cls, privileged) in expected.items():
        policy = build_policy(load_agent(name), world, DT)
        assert type(policy) is cls and isinstance(policy, Policy)
        assert getattr(policy, "privileged_keys", ()) == privileged
    assert validate_params(PaperLanderParams, load_agent("level2_paper_rule")).sigma == 150.0


def test_build_policy_errors_name_the_file(world):
    agent = load_agent("level2_paper_rule")
    unknown = agent.model_copy(update={"policy": "x", "source": "a.yaml"})
    with pytest.raises(
        ValueError, match=r"^a\.yaml: policy: unknown policy 'x' \(known: learned_lander, no_avoidance, "
    ):
        build_policy(unknown, world, DT)
    wrong_role = agent.model_copy(update={"role": "level_1", "source": "b.yaml"})
    with pytest.raises(ValueError, match=r"^b\.yaml: role: policy 'paper_lander' flies level_2, not level_1"):
        build_policy(wrong_role, world, DT)
    bad = agent.model_copy(update={"params": {**agent.params, "sigma": -1}, "source": "c.yaml"})
    with pytest.raises(ValueError, match=r"^c\.yaml: params\.sigma: "):
        build_policy(bad, world, DT)


@pytest.mark.slow
def test_policies_import_light():
    code = (
        "import sys, marl_land.policies, marl_land.policies.registry as s, marl_land.config as c;"
        "w = c.load_world('paper_lab');"
        "s.build_policy(c.load_agent('level2_paper_rule'), w, 1/48);"
        "print('torch' in sys.modules)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"
