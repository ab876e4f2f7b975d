"""``marl-land bench soak``: its figures, on a few short episodes (nothing may stay open)."""

from __future__ import annotations

import json

import pytest

from marl_land.bench import soak
from marl_land.cli import main

KEYS = {"episodes", "rss_growth_mb", "fds_start", "fds_end", "clients_start", "clients_end"}


@pytest.mark.slow
def test_soak_prints_both_modes_and_closes_what_it_opened(capsys: pytest.CaptureFixture[str]) -> None:
    argv = ["bench", "soak", "--soak-episodes", "4", "--render-episodes", "2", "--steps", "12"]
    assert main([*argv, "--episodes-per-env", "2", "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    assert set(result) == {"no_render", "render"}
    assert set(result["no_render"]) >= KEYS and set(result["render"]) >= KEYS
    assert (result["no_render"]["episodes"], result["render"]["episodes"]) == (4, 2)
    for mode in result.values():
        assert mode["steps_per_episode"] == 12
        assert mode["fds_end"] == mode["fds_start"] > 0
        assert mode["clients_end"] == mode["clients_start"] == soak.pybullet_clients()
    assert soak.rss_mb() > 10


def test_the_counts_are_checked(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as info:
        main(["bench", "soak", "--steps", "0"])
    assert info.value.code == 2 and "expected a positive integer" in capsys.readouterr().err
    with pytest.raises(ValueError, match="must be >= 1"):
        soak.soak("paper_lab", False, episodes=0, steps=1)


def test_a_leaked_client_is_counted() -> None:
    import pybullet as p

    before = soak.pybullet_clients()
    client = p.connect(p.DIRECT)
    try:
        assert soak.pybullet_clients() == before + 1
    finally:
        p.disconnect(physicsClientId=client)
    assert soak.pybullet_clients() == before
