"""The result of a training run (`TrainResult`) and its checkpoint, an atomic .npz.

    result = TrainResult.empty(settings, sim.checksum)   # states (n, D), alphas (n, D + 1), ...
    result.save_checkpoint(path); TrainResult.load_checkpoint(path, settings, sim.checksum)

A checkpoint belongs to one `fingerprint` (the settings and the graph checksum) and is refused
for any other.
"""

from __future__ import annotations

import hashlib
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mocap.artifacts import load_npz, save_npz
from mocap.errors import ArtifactError

from .sampling import SampleResult
from .settings import TrainSettings

CHECKPOINT_KIND = "training-checkpoint"
CHECKPOINT_VERSION = 2


def fingerprint(settings: TrainSettings, checksum: str) -> str:
    """What a checkpoint belongs to: the settings and the graph."""
    return hashlib.sha256((settings.to_json() + checksum).encode()).hexdigest()


@dataclass
class TrainResult:
    """All sample states of a run, in index order (n,): states (n, D), alphas (n, P), scores,
    mean scores; nodes, starts (n, 3), t0s, scenario indices; the settings and graph checksum."""

    settings: TrainSettings
    graph_checksum: str
    states: np.ndarray
    alphas: np.ndarray
    scores: np.ndarray
    mean_scores: np.ndarray
    scenarios: np.ndarray
    nodes: np.ndarray
    starts: np.ndarray
    t0s: np.ndarray
    done: np.ndarray

    @classmethod
    def empty(cls, settings: TrainSettings, checksum: str) -> TrainResult:
        n = settings.budget.states
        d = settings.spec.dim
        return cls(
            settings,
            checksum,
            np.zeros((n, d)),
            np.zeros((n, d + 1)),
            np.full(n, np.nan),
            np.full(n, np.nan),
            np.zeros(n, dtype=np.int64),
            np.zeros(n, dtype=np.int64),
            np.zeros((n, 3)),
            np.zeros(n),
            np.zeros(n, dtype=bool),
        )

    def add(self, r: SampleResult) -> None:
        i = r.index
        self.states[i], self.alphas[i] = r.state, r.alpha
        self.scores[i], self.mean_scores[i] = r.score, r.mean_score
        self.scenarios[i], self.nodes[i], self.starts[i], self.t0s[i] = (
            r.scenario,
            r.node,
            r.start,
            r.t0,
        )
        self.done[i] = True

    @property
    def complete(self) -> bool:
        return bool(self.done.all())

    _ARRAYS = (
        "states",
        "alphas",
        "scores",
        "mean_scores",
        "scenarios",
        "nodes",
        "starts",
        "t0s",
        "done",
    )

    def save_checkpoint(self, path: str | os.PathLike) -> Path:
        """Atomic checkpoint of the finished sample states."""
        arrays = {k: getattr(self, k) for k in self._ARRAYS}
        arrays.update(
            settings=np.array(self.settings.to_json()),
            graph_checksum=np.array(self.graph_checksum),
            fingerprint=np.array(fingerprint(self.settings, self.graph_checksum)),
        )
        return save_npz(path, CHECKPOINT_KIND, CHECKPOINT_VERSION, arrays)

    @classmethod
    def load_checkpoint(cls, path, settings: TrainSettings, checksum: str) -> TrainResult:
        """Read a checkpoint and check it belongs to these settings and this graph."""
        d = load_npz(
            path,
            CHECKPOINT_KIND,
            CHECKPOINT_VERSION,
            (*cls._ARRAYS, "settings", "graph_checksum", "fingerprint"),
            optional=(),
            remake="remove it (pipeline train without --resume starts over)",
        )
        if str(d["graph_checksum"]) != checksum:
            raise ArtifactError(str(path), "checkpoint was made with a different motion graph")
        if str(d["fingerprint"]) != fingerprint(settings, checksum):
            raise ArtifactError(
                str(path),
                "checkpoint was made with different training settings "
                "(budget, state, seed, ...); remove it or use the same options",
            )
        out = cls.empty(settings, checksum)
        for k in cls._ARRAYS:
            a = d[k]
            if a.shape != getattr(out, k).shape:
                raise ArtifactError(str(path), f"checkpoint array {k!r} has shape {a.shape}")
            setattr(out, k, a.astype(getattr(out, k).dtype))
        return out
