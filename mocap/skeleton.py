"""Skeletons, clips and forward kinematics: arrays over frames and joints, meters and seconds."""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from . import quat

POSITION_CHANNELS = ("Xposition", "Yposition", "Zposition")
ROTATION_CHANNELS = ("Xrotation", "Yrotation", "Zrotation")


@dataclass(frozen=True, eq=False)
class Skeleton:
    """A joint hierarchy in depth-first order (parents come before children).

    names: (J,) joint names; parents: (J,) int parent index, -1 for the root;
    offsets: (J, 3) rest translation from the parent in meters;
    channels: per joint, the BVH channel names in file order (kept so clips write back as read);
    end_sites: (E,) parent joint of each End Site; end_offsets: (E, 3) meters.
    """

    names: tuple[str, ...]
    parents: np.ndarray
    offsets: np.ndarray
    channels: tuple[tuple[str, ...], ...]
    end_sites: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))
    end_offsets: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))

    @property
    def n_joints(self) -> int:
        return len(self.names)

    @property
    def pelvis(self) -> int:
        """The joint that carries the body: the first joint with two or more children.

        Files differ in where the world translation sits (CMU on the root `hip`, Bandai Namco on
        `Hips` under a ground-level `joint_Root`); the branching joint is the hips in both.
        """
        counts = np.bincount(self.parents[self.parents >= 0], minlength=self.n_joints)
        branching = np.flatnonzero(counts >= 2)
        return int(branching[0]) if branching.size else 0

    def index(self, name: str) -> int:
        return self.names.index(name)

    def rotation_order(self, j: int) -> str:
        """The joint's Euler order from its channels, e.g. "ZXY" ("" when it has none)."""
        return "".join(c[0] for c in self.channels[j] if c in ROTATION_CHANNELS)

    def has_position(self, j: int) -> bool:
        return any(c in POSITION_CHANNELS for c in self.channels[j])

    def same_as(self, other: Skeleton, tol: float = 1e-6) -> bool:
        """True when both have the same joints, parents and offsets (within tol meters)."""
        return (
            self.names == other.names
            and np.array_equal(self.parents, other.parents)
            and np.allclose(self.offsets, other.offsets, atol=tol)
        )


@dataclass(eq=False)
class Clip:
    """One motion: local joint transforms over frames.

    positions: (F, J, 3) local translations in meters (the offset, or the file's position channels);
    rotations: (F, J, 4) local unit quaternions (w, x, y, z); frame_time: seconds per frame.
    """

    skeleton: Skeleton
    positions: np.ndarray
    rotations: np.ndarray
    frame_time: float
    name: str = ""
    source: str = ""

    @property
    def n_frames(self) -> int:
        return int(self.rotations.shape[0])

    @property
    def fps(self) -> float:
        return 1.0 / self.frame_time

    @property
    def duration(self) -> float:
        """Seconds from the first to the last frame."""
        return (self.n_frames - 1) * self.frame_time

    @property
    def root_positions(self) -> np.ndarray:
        """(F, 3) world position of the pelvis in meters."""
        return forward_kinematics(self.skeleton, self.positions, self.rotations, upto=self.skeleton.pelvis)[1][
            :, self.skeleton.pelvis
        ]

    def world(self) -> tuple[np.ndarray, np.ndarray]:
        """World rotations (F, J, 4) and positions (F, J, 3) in meters."""
        return forward_kinematics(self.skeleton, self.positions, self.rotations)

    def slice(self, start: int, stop: int) -> Clip:
        return replace(self, positions=self.positions[start:stop], rotations=self.rotations[start:stop])


def forward_kinematics(
    skeleton: Skeleton, positions: np.ndarray, rotations: np.ndarray, upto: int | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """World rotations (..., J, 4) and positions (..., J, 3) from local ones.

    One pass down the joint order, vectorized over all leading axes (frames, agents).
    With `upto`, joints after that index are left at zero (a cheap root-only query).
    """
    parents = skeleton.parents
    n = len(parents) if upto is None else upto + 1
    world_rot = np.zeros_like(rotations, dtype=float)
    world_pos = np.zeros_like(positions, dtype=float)
    for j in range(n):
        p = parents[j]
        if p < 0:
            world_rot[..., j, :] = rotations[..., j, :]
            world_pos[..., j, :] = positions[..., j, :]
        else:
            world_rot[..., j, :] = quat.mul(world_rot[..., p, :], rotations[..., j, :])
            world_pos[..., j, :] = world_pos[..., p, :] + quat.mul_vec(
                world_rot[..., p, :], positions[..., j, :]
            )
    return world_rot, world_pos


def end_site_positions(skeleton: Skeleton, world_rot: np.ndarray, world_pos: np.ndarray) -> np.ndarray:
    """World positions (..., E, 3) of the End Sites from world joint transforms."""
    e = skeleton.end_sites
    return world_pos[..., e, :] + quat.mul_vec(world_rot[..., e, :], skeleton.end_offsets)
