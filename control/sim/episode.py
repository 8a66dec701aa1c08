"""The one episode loop: agents and world in lock step, frame by frame.

    play(simulation, n_frames, decide, before=None, after=None)

Every frame: the agents at branch points are observed and `decide(idx)` chooses for them (and
applies its choice with `simulation.choose`), `before(j)` sees the frame about to be played, the
world and the agents advance one frame, and `after(j, reward (A,), terms)` sees what it scored.
Rollouts, evaluation runs, batches and the live demo all play through it.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from ..world.reward import RewardTerms
from .simulation import Simulation


def play(
    simulation: Simulation,
    n_frames: int,
    decide: Callable[[np.ndarray], None],
    before: Callable[[int], None] | None = None,
    after: Callable[[int, np.ndarray, RewardTerms], None] | None = None,
) -> None:
    """Play n_frames frames of `simulation` (see the module docstring)."""
    for j in range(int(n_frames)):  # frames are sequential: the world and agents move together
        idx = simulation.observe()
        if len(idx):
            decide(idx)
        if before is not None:
            before(j)
        r, terms = simulation.advance()
        if after is not None:
            after(j, r, terms)
