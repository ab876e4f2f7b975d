"""Decision code: observation in, normalised ``rc`` action out (:class:`~marl_land.policies.base.Policy`).

Policies never import the simulator or the environment (docs/architecture.md, enforced by
``tests/test_layering.py``); each is built from its agent file's parameters and its role's static spec by
:func:`marl_land.policies.registry.build_policy`, whose :data:`~marl_land.policies.registry.POLICIES` is the
one list of the agent files' ``policy:`` names, the role each flies and its class.

The classes (and ``build_policy``) are imported on first use, so ``import marl_land.policies`` stays light
(no OpenCV, no torch: the YOLO detector is loaded only when a detecting lander sees its first frame).
"""

from __future__ import annotations

from importlib import import_module

from marl_land.policies.base import Policy

_LAZY = {
    "TagFollower": "marl_land.policies.tag_follower",
    "TagFollowerParams": "marl_land.policies.tag_follower",
    "TagFollowerSpec": "marl_land.policies.tag_follower",
    "LanderSpec": "marl_land.policies.lander",
    "PaperLander": "marl_land.policies.paper_lander",
    "PaperLanderParams": "marl_land.policies.paper_lander",
    "TrackingLander": "marl_land.policies.tracking_lander",
    "TrackingLanderParams": "marl_land.policies.tracking_lander",
    "NoAvoidanceLander": "marl_land.policies.no_avoidance",
    "NoAvoidanceParams": "marl_land.policies.no_avoidance",
    "LearnedLander": "marl_land.policies.learned",
    "LearnedLanderParams": "marl_land.policies.learned",
    "FeatureBuilder": "marl_land.policies.learned",
    "POLICIES": "marl_land.policies.registry",
    "build_policy": "marl_land.policies.registry",
}

__all__ = ["Policy", *sorted(_LAZY)]


def __getattr__(name: str) -> object:
    if name in _LAZY:
        return getattr(import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'marl_land.policies' has no attribute {name!r}")
