"""The Gymnasium environments: Gymnasium's own checks, masks, seeds, rewards, pictures, vectors."""

from __future__ import annotations

import subprocess
import sys
import warnings

import numpy as np
import pytest

gymnasium = pytest.importorskip("gymnasium", reason='needs the rl extra: pip install -e ".[rl]"')

from gymnasium.utils.env_checker import check_env, data_equivalence  # noqa: E402
from gymnasium.vector import SyncVectorEnv  # noqa: E402

from control.env import ENV_ID, HostileWorldEnv, HostileWorldVectorEnv, default_graph  # noqa: E402
from control.learn.settings import TrainSettings  # noqa: E402
from control.sim.episode import play  # noqa: E402
from control.sim.simgraph import SimGraph  # noqa: E402
from control.sim.simulation import Simulation  # noqa: E402
from control.sim.toy import toy_graph  # noqa: E402
from control.world.model import Crate, Enemy, Track, World  # noqa: E402
from control.world.reward import reward  # noqa: E402
from control.world.scenes import Scene  # noqa: E402
from mocap.errors import ConfigError  # noqa: E402

ONE = np.zeros(1, dtype=np.int64)


@pytest.fixture(scope="module")
def toy():
    """The toy graph: every node has all K = 8 alternatives, so unmasked samples are valid."""
    return SimGraph.from_graph(toy_graph())


def masked_actions(space, masks: np.ndarray) -> np.ndarray:
    """One valid action per row of masks (N, K), from `space`'s generator."""
    return np.array([space.sample(mask=m.astype(np.int8)) for m in masks])


def test_gymnasium_check_env_passes_without_warnings(toy):
    env = gymnasium.make(ENV_ID, graph=toy, max_frames=90, render_size=(320, 240))
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # float precision, bounds, dtypes, render: all must be clean
        check_env(env.unwrapped)
    assert isinstance(env.unwrapped, gymnasium.Env)


def test_make_with_no_arguments_and_the_layout_of_an_observation():
    env = gymnasium.make(ENV_ID)
    obs, info = env.reset(seed=0)
    d, k = TrainSettings().spec.dim, default_graph().max_alternatives
    assert d == 36 and k == 5  # the trained controllers' layout; the synthetic clips' graph
    want = {"state": (d,), "alternatives": (k, d), "distance": (k,), "action_mask": (k,)}
    assert {key: obs[key].shape for key in want} == want and obs["frame"].tolist() == [0]
    assert obs in env.observation_space and env.action_space == gymnasium.spaces.Discrete(k)
    obs, r, terminated, truncated, info = env.step(env.action_space.sample(obs["action_mask"]))
    assert obs["frame"][0] > 0 and r < 0 and terminated is False and truncated is False
    env.close()
    env.close()


def test_registration_without_importing_control_env_and_control_without_gymnasium():
    code = (
        "import sys, gymnasium; import control, control.sim.simulation, control.learn.controller;"
        " import pipeline.cli; assert 'control.env' not in sys.modules;"
        " env = gymnasium.make('control.env:skulk/HostileWorld-v0'); env.reset(seed=1);"
        " print(type(env.unwrapped).__name__)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "HostileWorldEnv"
    code = (
        "import sys, control, control.sim.simulation, control.learn.controller, pipeline.cli;"
        " print('gymnasium' in sys.modules)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


def test_masks_agree_with_the_alternatives_on_every_step_of_a_random_rollout():
    env = HostileWorldEnv(max_frames=300)
    env.action_space.seed(4)
    obs, info = env.reset(seed=4)
    g, steps, padded, truncated = env.episode.graph, 0, 0, False
    while not truncated:
        s = env.simulation
        valid = s.alternatives(ONE).valid[0]  # the simulation's own alternatives here
        assert valid.sum() == g.n_alts[s.node[0]] >= 2
        for mask in (obs["action_mask"], info["action_mask"], env.action_masks()):
            assert np.array_equal(mask.astype(bool), valid)
        off = ~valid
        assert not obs["alternatives"][off].any() and not obs["distance"][off].any()
        assert obs in env.observation_space
        if off.any():
            padded += 1
            with pytest.raises(ConfigError, match="not an alternative at this branch point"):
                env.step(int(np.flatnonzero(off)[0]))
        obs, r, terminated, truncated, info = env.step(env.action_space.sample(obs["action_mask"]))
        steps += 1
    assert padded > 0 and steps > 10 and env.simulation.j == 300 and obs["frame"][0] == 300
    assert not obs["action_mask"].any() and not env.action_masks().any()  # no action after the end
    with pytest.raises(ConfigError, match="ended"):
        env.step(0)


def rollout(env, seed: int, n: int) -> tuple[list, list]:
    """Observations and rewards of n steps after reset(seed), actions from a generator seeded
    by `seed` among the valid ones."""
    env.action_space.seed(seed)
    obs, _ = env.reset(seed=seed)
    seen, rewards = [obs], []
    for _ in range(n):
        obs, r, _, _, _ = env.step(env.action_space.sample(obs["action_mask"]))
        seen.append(obs)
        rewards.append(r)
    return seen, rewards


def test_reset_seed_determinism():
    a, b = HostileWorldEnv(), HostileWorldEnv()
    obs_a, r_a = rollout(a, 11, 12)
    obs_b, r_b = rollout(b, 11, 12)
    assert data_equivalence(obs_a, obs_b, exact=True) and r_a == r_b
    obs_c, _ = rollout(b, 12, 12)
    assert not data_equivalence(obs_a, obs_c)


def test_step_rewards_are_eq1_summed_from_the_simulations_own_terms():
    """The rewards of a seeded rollout against an independent play of the same decisions
    through control.sim.episode.play, Eq. 1 combined by hand from the per-frame terms."""
    env = HostileWorldEnv(max_frames=240)
    env.action_space.seed(2)
    obs, _ = env.reset(seed=2)
    scene, node, root = env.scene, int(env.simulation.node[0]), env.simulation.root.copy()
    actions, frames, rewards, truncated = [], [], [], False
    while not truncated:
        actions.append(int(env.action_space.sample(obs["action_mask"])))
        obs, r, _, truncated, _ = env.step(actions[-1])
        frames.append(int(obs["frame"][0]))
        rewards.append(r)
    spec = TrainSettings().spec
    sim = Simulation(env.episode.graph, scene.world, spec, scene.target, root, node, 1)
    todo, per_frame = iter(actions), []

    def decide(idx):
        sim.choose(idx, np.array([next(todo)]))

    def after(j, r, terms):  # Eq. 1: -w_I I - w_F F - w_Y ||y - p||, w = 1000, 1000, 1 / m
        per_frame.append(-1000.0 * terms.intersect[0] - 1000.0 * terms.seen[0] - terms.distance[0])

    play(sim, 240, decide, after=after)
    edges = np.concatenate([[0], frames])
    want = [sum(per_frame[a:b]) for a, b in zip(edges[:-1], edges[1:], strict=True)]
    assert len(rewards) > 5 and rewards == pytest.approx(want, rel=1e-12, abs=1e-9)


def test_a_step_reward_from_the_world_geometry(toy):
    """Walking straight at 1.4 m/s from the origin toward a waypoint that stays put within the
    first half second (no replan, no corner reached): 15 rewards recomputed from the world."""
    world = World(
        crates=[Crate((1, 1), Track.static((0.0, 2.0)))], enemies=[Enemy(Track.static((4.0, 4.0)))]
    )
    scene = Scene("straight", world, np.zeros(2), 0.0, np.array([0.0, 6.0]), 60)
    env = HostileWorldEnv(toy, scene=scene)
    env.reset(seed=0, options={"node": 1})
    wp0 = env.simulation.waypoints.copy()
    _, r, _, _, _ = env.step(1)  # keep walking straight for one 15-frame edge
    want = sum(
        reward(world.at(j / 30.0), np.array([[0.0, 1.4 * j / 30.0]]), wp0)[0] for j in range(15)
    )
    assert r == pytest.approx(want, rel=1e-9) and r < -1000  # seen on every frame


def test_rendered_frame_is_a_top_view(toy):
    env = gymnasium.make(ENV_ID, graph=toy, render_mode="rgb_array", render_size=(480, 360))
    env.reset(seed=5)
    env.step(4)  # run
    img = env.render()
    assert img.shape == (360, 480, 3) and img.dtype == np.uint8
    colors = {tuple(c) for c in img.reshape(-1, 3)[::7]}
    assert len(colors) > 50  # not blank: ground, crates, bins, path, labels
    crate = np.array([0xA0, 0x70, 0x3C])  # pipeline.plots.world.COLORS["crate"]
    assert (np.abs(img.astype(int) - crate).max(axis=-1) < 8).sum() > 100
    env.close()
    with pytest.warns(UserWarning, match="render_mode"):
        assert HostileWorldEnv(toy).render() is None


def test_vector_env_matches_gymnasiums_sync_vector_env_through_autoresets():
    """N = 3 agents on the synthetic clips' graph: every step equals Gymnasium's SyncVectorEnv
    over the single environment (seeds s + i, next-step autoreset), the agents' clocks differ."""
    n, frames = 3, 45
    native = HostileWorldVectorEnv(n, max_frames=frames)
    sync = SyncVectorEnv([lambda: HostileWorldEnv(max_frames=frames) for _ in range(n)])
    assert native.observation_space == sync.observation_space
    assert native.action_space == sync.action_space and native.metadata["autoreset_mode"].value
    obs_a, info_a = native.reset(seed=7)
    obs_b, info_b = sync.reset(seed=7)
    assert data_equivalence(obs_a, obs_b, exact=True) and data_equivalence(info_a, info_b)
    rng, clocks_differ, resets = np.random.default_rng(0), False, 0
    for _ in range(16):
        masks = native.action_masks()
        assert np.array_equal(masks, obs_a["action_mask"].astype(bool))
        actions = np.array([rng.choice(np.flatnonzero(m)) if m.any() else 0 for m in masks])
        ended = obs_a["frame"][:, 0] >= frames
        obs_a, r_a, te_a, tr_a, info_a = native.step(actions)
        obs_b, r_b, te_b, tr_b, info_b = sync.step(actions)
        assert obs_a in native.observation_space and r_a.shape == (n,) and r_a.dtype == float
        assert data_equivalence(obs_a, obs_b, exact=True) and np.array_equal(r_a, r_b)
        assert np.array_equal(tr_a, tr_b) and not te_a.any() and not te_b.any()
        assert data_equivalence(info_a, info_b)
        # Next-step autoreset: an agent that ended starts over, reward 0, frame 0.
        assert np.all(obs_a["frame"][ended, 0] == 0) and np.all(r_a[ended] == 0)
        resets += int(ended.sum())
        clocks_differ |= len(set(obs_a["frame"][:, 0].tolist())) > 1
    assert resets >= n and clocks_differ
    native.close()
    native.close()


def test_vector_agent_equals_the_single_env_and_make_vec(toy):
    vec = gymnasium.make_vec(
        ENV_ID, num_envs=2, vectorization_mode="vector_entry_point", graph=toy, max_frames=60
    )
    assert isinstance(vec.unwrapped, HostileWorldVectorEnv)
    single = HostileWorldEnv(toy, max_frames=60)
    obs_v, _ = vec.reset(seed=20)
    obs_s, _ = single.reset(seed=21)  # agent 1 of reset(seed=20)
    ended, resets = False, 0
    for step in range(10):
        assert data_equivalence({k: v[1] for k, v in obs_v.items()}, obs_s, exact=True)
        a = (3 * step) % 8
        obs_v, r_v, _, tr_v, _ = vec.step(np.array([step % 8, a]))
        if ended:  # the vector's next-step autoreset is the single env's reset()
            obs_s, _ = single.reset()
            assert r_v[1] == 0 and not tr_v[1]
            resets += 1
        else:
            obs_s, r_s, _, tr_s, _ = single.step(a)
            assert r_v[1] == r_s and tr_v[1] == tr_s
        ended = bool(tr_v[1])
    assert resets == 2  # 15-frame toy edges: truncated after 4 steps, autoreset on the 5th
    with pytest.raises(ConfigError, match="reset"):
        HostileWorldVectorEnv(2, graph=toy).step(np.zeros(2, dtype=int))
