"""The controller artifact, run-time decisions, baselines and `pipeline train`."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from control.agent.layout import CONTINUATIONS, RING_EDGES, TRAINING_SPEC, StateSpec
from control.learn.controller import Controller, greedy_path_following, random_walk
from control.learn.runner import train
from control.learn.settings import Budget, TrainSettings
from control.sim.simgraph import SimGraph
from control.sim.simulation import Simulation
from control.sim.toy import toy_graph
from control.world.model import Crate, Track, World
from graph.io import save_graph
from mocap.errors import ArtifactError
from pipeline.cli import main

SETTINGS = TrainSettings(budget=Budget(4, 2, 32, rollout=2.0), seed=1)
PIPELINE = [sys.executable, "-m", "pipeline"]


@pytest.fixture(scope="module")
def toy(tmp_path_factory):
    g = toy_graph()
    path = tmp_path_factory.mktemp("graph") / "toy.npz"
    save_graph(path, g)
    return g, SimGraph.from_graph(g), path


@pytest.fixture(scope="module")
def trained(toy):
    return Controller.from_training(train(toy[1], SETTINGS, workers=0))


def test_save_load_round_trip(trained, toy, tmp_path):
    path = trained.save(tmp_path / "c.npz")
    back = Controller.load(path, graph=toy[1])
    np.testing.assert_array_equal(back.states, trained.states)
    np.testing.assert_array_equal(back.alphas, trained.alphas)
    assert back.spec == trained.spec and back.graph_checksum == toy[1].checksum
    q = (np.random.default_rng(0).random((10, trained.spec.dim)) < 0.3).astype(float)
    np.testing.assert_array_equal(back.alpha(q), trained.alpha(q))


def test_mismatched_graph_and_corrupt_files_are_refused(trained, tmp_path):
    path = trained.save(tmp_path / "c.npz")
    other = SimGraph.from_graph(toy_graph(edge_frames=12))
    with pytest.raises(ArtifactError, match="different motion graph"):
        Controller.load(path, graph=other)
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"PK\x03\x04 broken")
    with pytest.raises(ArtifactError):
        Controller.load(bad)
    with pytest.raises(ArtifactError, match="expected a controller"):
        Controller.load(save_graph(tmp_path / "g.npz", toy_graph()))


def test_learned_controller_returns_sample_alpha_at_sample_states(trained):
    for i in range(len(trained.states)):
        same = np.all(trained.states == trained.states[i], axis=1)
        np.testing.assert_allclose(
            trained.alpha(trained.states[i]), trained.alphas[same].mean(axis=0)
        )


def test_greedy_path_following_takes_the_alternative_closest_to_the_waypoint(toy):
    _, sim, _ = toy
    ctl = greedy_path_following()
    world = World(crates=[Crate((1, 1), Track.static((3.0, 3.0)))])
    s = Simulation(sim, world, ctl.spec, (0.0, 8.0), (0, 0, 0.4), 1, n_agents=1)
    idx = s.observe()
    alts = s.alternatives(idx)
    chosen_alts, f, chosen = ctl.decide(s, idx)
    s.choose(idx, chosen)
    k = int(np.argmin(np.where(alts.valid[0], alts.distance[0], np.inf)))
    assert chosen[0] == k and chosen_alts.edges[0, k] == alts.edges[0, k]
    np.testing.assert_allclose(f[0][alts.valid[0]], -alts.distance[0][alts.valid[0]])
    assert s.frame[0] == sim.alt_start[1, k]


def test_random_walk_uses_every_alternative(toy):
    _, sim, _ = toy
    ctl = random_walk(seed=3)
    s = Simulation(sim, World(), ctl.spec, (0, 5), (0, 0, 0), 0, n_agents=400)
    idx = s.observe()
    alts, _, k = ctl.decide(s, idx, np.random.default_rng(3))
    edges = alts.edges[np.arange(len(idx)), k]
    counts = np.bincount(edges, minlength=8)[:8]
    assert counts.min() > 25  # 8 alternatives, 400 agents: 50 each on average


def test_reduced_state_controller_layout(toy):
    reduced = TrainSettings(
        budget=Budget(2, 2, 16, 1.0), spec=TRAINING_SPEC.with_mode("no-obstacles")
    )
    r = train(toy[1], reduced, workers=0)
    ctl = Controller.from_training(r)
    # Enemy bit, standing bit, patience, alpha_n (no contact component: it belongs to the bins).
    assert ctl.spec == StateSpec(
        "no-obstacles",
        RING_EDGES,
        standing=True,
        continuations=CONTINUATIONS,
        midway=True,
        patience=True,
        contact=True,
        contact_via=4,
        aware=True,
        sight_spread=0.2,
        settle=3.0,
        crate_memory=12.0,
    )
    assert ctl.spec.dim == 3 and ctl.alphas.shape == (2, 4)


def _cli(*args, **kw):
    return subprocess.run([*PIPELINE, *map(str, args)], capture_output=True, text=True, **kw)


def test_pipeline_train_writes_a_loadable_controller(toy, tmp_path):
    out = tmp_path / "c.npz"
    p = _cli(
        "train",
        toy[2],
        "-o",
        out,
        "--budget",
        "small",
        "--states",
        3,
        "--alphas",
        16,
        "--workers",
        0,
        "--seed",
        4,
    )
    assert p.returncode == 0, p.stderr
    ctl = Controller.load(out, graph=toy[1])
    assert len(ctl.states) == 3 and ctl.alphas.shape == (3, 37)
    assert "3 sample states x 16 alphas" in p.stdout
    assert p.stderr == ""  # no progress bar on a pipe (tests/test_progress.py has the terminal)


def test_pipeline_train_bad_inputs_exit_2_with_one_line(toy, tmp_path):
    p = _cli("train", tmp_path / "missing.npz", "-o", tmp_path / "c.npz")
    assert p.returncode == 2 and p.stderr.count("\n") == 1 and "missing.npz" in p.stderr
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"garbage")
    p = _cli("train", bad, "-o", tmp_path / "c.npz")
    assert p.returncode == 2 and "bad.npz" in p.stderr and "Traceback" not in p.stderr
    p = _cli("train", toy[2], "-o", tmp_path / "c.npz", "--states", "0")
    assert p.returncode == 2
    assert not (tmp_path / "c.npz").exists()


# 30 states of 2 x 24 alphas on the toy graph, about 0.25 s of work each: seconds of work are
# left for the 2 Dask workers when the first state is saved.
INTERRUPTED = ["--budget", "small", "--states", 30, "--alphas", 24]


def _interrupted_training(toy, tmp_path, sig: int, group: bool) -> subprocess.CompletedProcess:
    """Start `pipeline train` on 2 Dask workers and send `sig` once its first state is saved."""
    args = ["train", toy[2], *INTERRUPTED]
    ck = tmp_path / "c.ckpt.npz"
    proc = subprocess.Popen(
        [*PIPELINE, *map(str, args), "--workers", "2", "-o", tmp_path / "c.npz"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
        # As at a terminal even when the tests run in the background (`cmd &` starts with SIGINT
        # ignored, which a child inherits and Python then keeps).
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    # The event: the checkpoint is written (atomically) after each finished state, so once it
    # exists the run is inside its loop over finished states, with most of the 30 still to do.
    deadline = time.time() + 120
    while not ck.exists() and proc.poll() is None and time.time() < deadline:
        time.sleep(0.02)
    assert ck.exists(), "training wrote no checkpoint"
    # Ctrl-C at a terminal reaches the whole process group, Dask workers included; a `kill`
    # reaches the one process.
    os.killpg(proc.pid, sig) if group else os.kill(proc.pid, sig)
    out, err = proc.communicate(timeout=120)
    return subprocess.CompletedProcess(proc.args, proc.returncode, out, err)


@pytest.mark.parametrize("sig, group", [(signal.SIGINT, True), (signal.SIGTERM, False)])
def test_an_interrupt_leaves_one_line_and_a_checkpoint_that_resumes(toy, tmp_path, sig, group):
    from control.learn.checkpoints import TrainResult

    p = _interrupted_training(toy, tmp_path, sig, group)
    assert p.returncode == 130, p.stderr
    assert "Traceback" not in p.stderr and "CRITICAL" not in p.stderr, p.stderr
    assert p.stderr.rstrip().endswith("pipeline train: interrupted"), p.stderr
    assert not (tmp_path / "c.npz").exists()
    assert [f.name for f in tmp_path.iterdir() if f.name.startswith(".")] == []  # no temp left
    ck = tmp_path / "c.ckpt.npz"
    part = TrainResult.load_checkpoint(ck, TrainSettings(budget=Budget(30, 2, 24)), toy[1].checksum)
    assert 0 < part.done.sum() < 30
    if sig != signal.SIGINT:
        return  # resuming is the same whichever signal stopped the run
    args = ["train", toy[2], *INTERRUPTED]
    p = _cli(*args, "--workers", 2, "-o", tmp_path / "c.npz", "--resume")
    assert p.returncode == 0, p.stderr
    assert "no checkpoint" not in p.stderr and not ck.exists()  # resumed, then removed
    assert p.stdout.startswith(f"wrote {tmp_path / 'c.npz'}: full controller, 30 sample states")
    # The same training uninterrupted, in this process without Dask (the number of workers does
    # not change the controller: tests/test_training.py).
    assert main([*map(str, args), "--workers", "0", "-o", str(tmp_path / "d.npz")]) == 0
    a, b = Controller.load(tmp_path / "c.npz"), Controller.load(tmp_path / "d.npz")
    np.testing.assert_array_equal(a.alphas, b.alphas)
    np.testing.assert_array_equal(a.states, b.states)


# -- Acceptance: a default-budget controller on the Bandai Namco graph beats greedy path following.


def _evaluate(ctl, sim, n_scenes=12, frames=300, agents=8):
    """Mean reward per frame (and collision, seen fractions) over held-out random scenarios."""
    from control.sim.rollout import run
    from control.world.scenario import random_scenario

    rewards, hit, seen = [], [], []
    for i in range(n_scenes):
        scene = random_scenario(50_000 + i)  # training draws scenarios from SeedSequence(seed, ..)
        nodes = sim.branch_nodes[
            np.random.default_rng(i).integers(len(sim.branch_nodes), size=agents)
        ]
        root = np.array([scene.start[0], scene.start[1], scene.start_heading])
        s = Simulation(sim, scene.world, ctl.spec, scene.target, root, nodes, agents)
        out = run(s, ctl.chooser(np.random.default_rng(i)), frames)
        rewards.append(out.mean_reward.mean())
        hit.append(out.intersect_frames.mean() / frames)
        seen.append(out.seen_frames.mean() / frames)
    return float(np.mean(rewards)), float(np.mean(hit)), float(np.mean(seen))


def test_default_budget_controller_beats_greedy_path_following(bandai_full_controller):
    sim, learned = bandai_full_controller
    mine = _evaluate(learned, sim)
    greedy = _evaluate(greedy_path_following(), sim)
    print(f"learned {mine}, greedy path following {greedy}")
    assert mine[0] > greedy[0]  # average reward per frame
    assert mine[1] < greedy[1]  # fewer frames in collision: it learned to use its bins
