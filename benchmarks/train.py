"""Training speed: batched lock-step rollouts vs one at a time, Dask scaling, the paper's budget.

    python benchmarks/train.py [graph.npz] [--paper-states N | --full]

Prints, in one run, on the Bandai Namco graph (built from ../shared/mocap/bandai-namco when no
graph is given):
1. rollout throughput (agent-frames/s) of one sample state's 3000 rollouts as one batch against a
   loop running the same kind of rollouts one agent at a time (measured on a subset of alphas, the
   per-rollout cost is constant), and their ratio (goal >= 50x);
2. the speed-up of 2 Dask workers over 1 on the same sample states (clusters started beforehand,
   so startup is not counted; goal >= 1.6x), beside the speed-up two plain numpy processes get
   on the machine at that moment (its ceiling when other jobs share the cores);
3. the time of the `paper` budget (750 states x 3000 alphas x 4 s) with one worker per core:
   measured in full with --full, else extrapolated from the first N states (default 60), which
   the output says (goal < 10 min).
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from dataclasses import replace
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

for _k in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_k, "1")

import numpy as np  # noqa: E402

from control.learn.runner import local_cluster, train  # noqa: E402
from control.learn.sampling import make_sample  # noqa: E402
from control.learn.settings import BUDGETS, TrainSettings  # noqa: E402
from control.sim.choice import AlphaChooser  # noqa: E402
from control.sim.rollout import rollout  # noqa: E402
from control.sim.simgraph import SimGraph  # noqa: E402


def load_sim(path: str | None) -> SimGraph:
    from graph.io import load_graph

    if path:
        return SimGraph.from_graph(load_graph(path))
    from graph.build import build_graph
    from mocap.motions import load_folder

    t = time.perf_counter()
    clips, _ = load_folder(REPO.parent / "shared" / "mocap" / "bandai-namco")
    g = build_graph(clips).graph
    print(
        f"built the Bandai Namco graph in {time.perf_counter() - t:.1f} s "
        f"({g.n_frames} frames, {len(g.branch_nodes)} branch nodes)"
    )
    return SimGraph.from_graph(g)


def throughput(sim: SimGraph, settings: TrainSettings, loop_agents: int) -> None:
    spec = settings.spec
    b = settings.budget
    frames = int(round(b.rollout * sim.fps))
    scene, root, node, t0 = make_sample(sim, settings, 0)
    rng = np.random.default_rng(0)
    alphas = settings.prior.sample(rng, b.alphas, spec)
    kw = dict(
        target=scene.target, root=root, node=node, n_frames=frames, t0=t0, gamma=settings.gamma
    )

    def batch():
        return rollout(
            sim,
            scene.world,
            spec,
            AlphaChooser(alphas, settings.temperature, np.random.default_rng(1)),
            n_agents=len(alphas),
            **kw,
        )

    batch()  # warm up
    t = time.perf_counter()
    batch()
    tb = time.perf_counter() - t
    t = time.perf_counter()
    for a in range(loop_agents):
        rollout(
            sim,
            scene.world,
            spec,
            AlphaChooser(alphas[a : a + 1], settings.temperature, np.random.default_rng(a)),
            n_agents=1,
            **kw,
        )
    tl = time.perf_counter() - t
    fb = len(alphas) * frames / tb
    fl = loop_agents * frames / tl
    print(
        f"rollouts: batched {len(alphas)} agents x {frames} frames in {tb:.2f} s = "
        f"{fb:,.0f} agent-frames/s; one at a time ({loop_agents} rollouts measured) "
        f"{fl:,.0f} agent-frames/s; speed-up {fb / fl:.0f}x (goal >= 50x)"
    )


def _busy(_: int) -> float:
    a = np.random.default_rng(0).random((300, 300))
    for _ in range(150):
        a = np.tanh(a @ a.T / 300.0)
    return float(a[0, 0])


def machine_ceiling() -> float:
    """The speed-up 2 processes get over 1 on a plain numpy loop right now (other load on a
    shared machine lowers it; Dask cannot beat it)."""
    import multiprocessing as mp

    t = time.perf_counter()
    for i in range(4):
        _busy(i)
    one = time.perf_counter() - t
    with mp.get_context("spawn").Pool(2) as pool:
        pool.map(_busy, range(2))  # start-up
        t = time.perf_counter()
        pool.map(_busy, range(4))
        two = time.perf_counter() - t
    return one / two


def scaling(sim: SimGraph, settings: TrainSettings, states: int) -> None:
    from dask.distributed import Client

    st = replace(settings, budget=replace(settings.budget, states=states))
    times = {}
    for n in (1, 2):
        cluster = local_cluster(n)
        with Client(cluster) as client:
            client.wait_for_workers(n)
            addr = cluster.scheduler_address
            # Warm up: every worker imports the code and receives the graph once.
            train(sim, replace(st, budget=replace(st.budget, states=2 * n)), scheduler=addr)
            t = time.perf_counter()
            r = train(sim, st, scheduler=addr)
            times[n] = time.perf_counter() - t
        cluster.close()
        assert r.complete
    ceiling = machine_ceiling()
    print(
        f"dask: {states} states x {st.budget.alphas} alphas: 1 worker {times[1]:.1f} s, "
        f"2 workers {times[2]:.1f} s; speed-up {times[1] / times[2]:.2f}x (goal >= 1.6x); "
        f"2 plain numpy processes get {ceiling:.2f}x on this machine right now "
        f"(load average {os.getloadavg()[0]:.1f})"
    )


def paper_budget(sim: SimGraph, states: int | None) -> None:
    settings = TrainSettings(budget=BUDGETS["paper"])
    total = settings.budget.states
    n = total if states is None else min(states, total)
    st = replace(settings, budget=replace(settings.budget, states=n))
    t = time.perf_counter()
    r = train(sim, st)  # LocalCluster, one worker per core (startup included)
    dt = time.perf_counter() - t
    assert r.complete
    cores = os.cpu_count()
    if n == total:
        print(
            f"paper budget ({total} states x 3000 alphas x 4 s) on {cores} cores: "
            f"measured {dt:.0f} s = {dt / 60:.1f} min (goal < 10 min)"
        )
    else:
        est = dt * total / n
        print(
            f"paper budget ({total} states x 3000 alphas x 4 s) on {cores} cores: "
            f"extrapolated from {n} states measured in {dt:.0f} s: {est:.0f} s = "
            f"{est / 60:.1f} min (goal < 10 min)"
        )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("graph", nargs="?", help="graph.npz (default: build the Bandai Namco graph)")
    ap.add_argument("--loop-agents", type=int, default=40)
    ap.add_argument("--scaling-states", type=int, default=60)
    ap.add_argument("--paper-states", type=int, default=60)
    ap.add_argument("--full", action="store_true", help="measure the whole paper budget")
    args = ap.parse_args()
    sim = load_sim(args.graph)
    paper = TrainSettings(budget=BUDGETS["paper"])
    throughput(sim, paper, args.loop_agents)
    scaling(sim, paper, args.scaling_states)
    paper_budget(sim, None if args.full else args.paper_states)


if __name__ == "__main__":
    main()
