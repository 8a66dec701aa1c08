"""The Gymnasium-style environments: reset/step signatures, rewards, lock-step vector form."""

from __future__ import annotations

import numpy as np
import pytest

from control.env import HostileWorldEnv, VectorHostileWorldEnv
from control.learn.settings import TrainSettings
from control.sim.simgraph import SimGraph
from control.sim.toy import toy_graph
from control.world.model import Crate, Enemy, Track, World
from control.world.reward import reward
from control.world.scenario import random_scenario
from mocap.errors import ConfigError


@pytest.fixture(scope="module")
def sim():
    return SimGraph.from_graph(toy_graph())


def test_reset_and_step_follow_the_gymnasium_signatures(sim):
    env = HostileWorldEnv(sim, random_scenario, max_frames=90)
    obs, info = env.reset(seed=3)
    assert set(obs) == {"state", "alternatives", "distance", "valid", "frame"}
    d = TrainSettings().spec.dim  # by default the layout trained controllers use
    assert d == 36 and obs["state"].shape == (d,) and obs["alternatives"].shape == (8, d)
    assert obs["valid"].all() and obs["frame"] == 0
    total, steps, truncated = 0.0, 0, False
    while not truncated:
        action = int(np.argmin(np.where(obs["valid"], obs["distance"], np.inf)))
        obs, r, terminated, truncated, info = env.step(action)
        assert isinstance(r, float) and terminated is False
        total += r
        steps += 1
    # Toy edges are 15 frames: one step per edge, 90 frames in 6 steps.
    assert steps == 6 and env.simulation.j == 90
    assert total < 0


def test_step_reward_is_eq1_summed_over_the_frames_played(sim):
    world = World(
        crates=[Crate((1, 1), Track.static((0.0, 2.0)))], enemies=[Enemy(Track.static((4.0, 4.0)))]
    )

    class Scene:
        start, start_heading, target, frames = np.zeros(2), 0.0, np.array([0.0, 6.0]), 60

    Scene.world = world
    env = HostileWorldEnv(sim, Scene(), max_frames=60)
    env.reset(seed=0, options={"node": 1})
    s = env.simulation
    root0, wp0 = s.root.copy(), s.waypoints.copy()
    _, r, _, _, _ = env.step(1)  # keep walking straight for one 15-frame edge
    # Walking straight at 1.4 m/s from the origin, toward a waypoint that stays put within the
    # first half second (no replan, no corner reached): recompute the 15 rewards.
    want = sum(
        reward(world.at(j / 30.0), root0[:, :2] + [0.0, 1.4 * j / 30.0], wp0)[0] for j in range(15)
    )
    assert r == pytest.approx(want, rel=1e-9)
    assert r < -1000  # in the enemy's sight on every frame


def test_vector_env_lock_step(sim):
    env = VectorHostileWorldEnv(sim, random_scenario, n_envs=5, max_frames=45)
    obs, info = env.reset(seed=1)
    assert obs["state"].shape == (5, TrainSettings().spec.dim) and info["waiting"].all()
    obs, r, term, trunc, info = env.step(np.array([0, 1, 2, 3, 4]))
    assert r.shape == (5,) and not trunc.any() and info["waiting"].any()
    # Different gaits, different places.
    assert len({tuple(np.round(p, 6)) for p in env.simulation.root[:, :2]}) == 5
    with pytest.raises(ConfigError):
        VectorHostileWorldEnv(sim, random_scenario).step(0)


def test_padding_slots_are_zero_and_the_valid_mask_picks_actions(bandai_dir):
    """On a real graph nodes have different out-degrees: slots past a node's alternatives read 0,
    and the docstring's masked greedy choice runs a whole episode."""
    from graph.build import build_graph
    from graph.sources import load_clips

    names = [f"dataset-2_{k}_normal_001.bvh" for k in ("walk", "walk-turn-left", "run")]
    clips = [load_clips(bandai_dir / n)[0][0] for n in names]
    sim = SimGraph.from_graph(build_graph(clips).graph)
    env = HostileWorldEnv(sim, random_scenario, max_frames=600)
    obs, _ = env.reset(seed=1)
    padded, truncated = 0, False
    while not truncated:
        off = ~obs["valid"]
        assert obs["valid"].sum() >= 1
        assert not obs["distance"][off].any() and not obs["alternatives"][off].any()
        padded += int(off.any())
        nearest = np.where(obs["valid"], obs["distance"], np.inf).argmin()
        obs, _, _, truncated, _ = env.step(int(nearest))
    assert padded > 0 and env.simulation.j == 600
