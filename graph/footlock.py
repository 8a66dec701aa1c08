"""Foot locking: a planted foot holds its world position and yaw, a two-bone IK reaches it.

During a contact (graph.contacts, stored per frame in the graph) the foot's offset from the
played motion grows by the opposite of the planted point's motion, so that point stands still:
the toe while the toe is planted, else the heel (the foot still rolls from heel to toe as the
clip does). The foot's yaw is held the same way. After the contact the offset is released with a
smoothstep over RELEASE_SECONDS, or by the next contact if that comes sooner, so the foot is
back on the played motion when it plants again. The hip and knee rotations come from
mocap.ik.two_bone_ik; the ankle's rotation is set so the foot has its corrected world rotation.
Everything is numpy over (runs, frames, legs): no loop over frames or agents.
"""

from __future__ import annotations

import numpy as np
from scipy.ndimage import maximum_filter1d, uniform_filter1d

from mocap import quat
from mocap.ik import two_bone_ik
from mocap.skeleton import forward_kinematics

from .contacts import TOE, Legs, contact_points, find_legs
from .motion_graph import MotionGraph, wrap_angle

RELEASE_SECONDS = 0.2
# A held foot the hip cannot reach lowers the pelvis: the drop each frame needs to bring every
# target within DROP_REACH x the leg's length, spread over +-DROP_SECONDS (a running maximum,
# then a moving average as wide: never below what a frame needs, and no pop).
DROP_REACH = 0.999
DROP_SECONDS = 0.1
# Bounds in leg lengths: a held foot follows the played one when it would be farther than
# MAX_OFFSET from it (a lock that drags the leg away from its pose is worse than a slide), and
# the pelvis drops at most MAX_DROP (beyond that the IK clamps the reach).
MAX_OFFSET = 0.4
MAX_DROP = 0.1
# A foot off the ground for fewer frames than this between two contacts stays planted: feet do
# not lift and plant again within a tenth of a second, and releasing in one frame would pop.
MIN_GAP_SECONDS = 0.1


def _shift(a: np.ndarray) -> np.ndarray:
    """a one frame later along axis 1 (frame 0 repeated)."""
    return np.concatenate([a[:, :1], a[:, :-1]], axis=1)


def _smoothstep(x: np.ndarray) -> np.ndarray:
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3.0 - 2.0 * x)


def close_gaps(contact: np.ndarray, frames: int) -> np.ndarray:
    """(B, T, L) contacts with gaps shorter than `frames` between two contacts filled."""
    b, t, legs = contact.shape
    idx = np.broadcast_to(np.arange(t)[None, :, None], contact.shape)
    last = np.maximum.accumulate(np.where(contact, idx, -1), axis=1)
    big = np.iinfo(np.int64).max // 4
    nxt = np.minimum.accumulate(np.where(contact, idx, big)[:, ::-1], axis=1)[:, ::-1]
    return contact | ((last >= 0) & (nxt - last - 1 < frames))


def lock_weights(contact: np.ndarray, release_frames: int) -> np.ndarray:
    """(B, T, L) lock weight: 1 in contact, then down to 0 by a smoothstep over
    `release_frames` or by the frame before the next contact. contact: (B, T, L) bool."""
    b, t, legs = contact.shape
    idx = np.broadcast_to(np.arange(t)[None, :, None], contact.shape)
    last = np.maximum.accumulate(np.where(contact, idx, -1), axis=1)
    big = np.iinfo(np.int64).max // 4
    nxt = np.minimum.accumulate(np.where(contact, idx, big)[:, ::-1], axis=1)[:, ::-1]
    span = np.minimum(release_frames, nxt - last - 1)
    since = idx - last
    w = 1.0 - _smoothstep(since / np.maximum(span, 1))
    return np.where(contact, 1.0, np.where(last < 0, 0.0, w))


def _held(step: np.ndarray, held: np.ndarray, start: np.ndarray) -> np.ndarray:
    """Minus the sum of `step` (B, T, L, ...) over held frames since each run's first frame:
    the offset that cancels a planted point's motion (constant between contacts)."""
    total = np.cumsum(step * held.reshape(held.shape + (1,) * (step.ndim - 3)), axis=1)
    t = held.shape[1]
    idx = np.where(start, np.arange(t)[None, :, None], 0)
    first = np.maximum.accumulate(idx, axis=1)
    first = first.reshape(first.shape + (1,) * (step.ndim - 3))
    return np.take_along_axis(total, np.broadcast_to(first, total.shape), axis=1) - total


def _rotvec_quat(v: np.ndarray) -> np.ndarray:
    """Unit quaternions (..., 4) of rotation vectors (..., 3) in radians."""
    angle = np.linalg.norm(v, axis=-1)
    axis = v / np.maximum(angle, 1e-12)[..., None]
    return quat.from_axis_angle(axis, angle)


def _foot_turn(legs: Legs, foot: np.ndarray, contact: np.ndarray) -> np.ndarray:
    """(B, T, L, 3) world rotation vector of each foot from the frame before: whole while heel
    and toe are planted (the foot is held flat), its yaw about +Y otherwise. foot: (B, T, L, 4)
    world rotations; contact: (B, T, L, 2)."""
    step = quat.mul(foot, quat.inv(_shift(foot)))
    step = np.where(step[..., :1] < 0, -step, step)
    sin = np.linalg.norm(step[..., 1:], axis=-1)
    whole = step[..., 1:] * (2 * np.arctan2(sin, step[..., 0]) / np.maximum(sin, 1e-12))[..., None]
    toe_dir = quat.mul_vec(foot, legs.toe)
    yaw = np.arctan2(toe_dir[..., 0], toe_dir[..., 2])
    turn = wrap_angle(yaw - _shift(yaw))
    about_y = np.stack([np.zeros_like(turn), turn, np.zeros_like(turn)], axis=-1)
    return np.where(contact.all(axis=-1)[..., None], whole, about_y)


def lock_feet(
    g: MotionGraph,
    frames: np.ndarray,
    positions: np.ndarray,
    rotations: np.ndarray,
    release: float = RELEASE_SECONDS,
    legs: Legs | None = None,
    contact: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Local positions (..., T, J, 3) and rotations (..., T, J, 4) with planted feet locked.

    frames: (..., T) stored frames played (their contacts, unless `contact` (..., T, L, 2) gives
    them); positions, rotations: the played local poses (graph.walk.place_frames), meters. Only
    hip, knee and ankle rotations change (and the pelvis height where a leg cannot reach).
    """
    legs = find_legs(g.skeleton) if legs is None else legs
    contact = g.contacts()[np.asarray(frames)] if contact is None else np.asarray(contact)
    rotations = np.asarray(rotations, dtype=float)
    if legs.n_legs == 0 or contact.shape[-2] == 0 or rotations.shape[-3] < 2:
        return np.asarray(positions, dtype=float), rotations
    lead = rotations.shape[:-3]
    t, j = rotations.shape[-3:-1]
    pos = np.broadcast_to(positions, lead + (t, j, 3)).reshape(-1, t, j, 3)
    rot = rotations.reshape(-1, t, j, 4)
    contact = contact.reshape(-1, t, legs.n_legs, 2)
    pos = np.array(pos, dtype=float)  # the pelvis may be lowered in place
    out = _lock(g, legs, pos, rot, contact, max(1, int(round(release * g.fps))))
    return pos.reshape(lead + (t, j, 3)), out.reshape(lead + (t, j, 4))


def pelvis_drop(hip: np.ndarray, target: np.ndarray, length: np.ndarray, half: int) -> np.ndarray:
    """(B, T) how far (m) to lower the pelvis so every leg reaches its ankle target.

    hip, target: (B, T, L, 3) world meters; length: (L,) thigh + shin; half: frames each side
    the drop is spread over (0: none)."""
    d = target - hip
    flat = np.hypot(d[..., 0], d[..., 2])
    room = np.sqrt(np.maximum((DROP_REACH * length) ** 2 - flat**2, 0.0))
    need = np.maximum(-d[..., 1] - room, 0.0).max(axis=-1)  # (B, T)
    if not need.any() or half == 0:
        return need
    wide = maximum_filter1d(need, 2 * half + 1, axis=1, mode="nearest")
    return uniform_filter1d(wide, 2 * half + 1, axis=1, mode="nearest")


def _lock(g: MotionGraph, legs: Legs, pos, rot, contact, release_frames: int) -> np.ndarray:
    """Locked local rotations (B, T, J, 4) of (B, T, J, ...) poses and (B, T, L, 2) contacts."""
    sk = g.skeleton
    wrot, wpos = forward_kinematics(sk, pos, rot)
    hip, knee, ankle = legs.chains.T
    planted = close_gaps(contact.any(axis=-1), max(1, int(round(MIN_GAP_SECONDS * g.fps))))
    held = planted & _shift(planted)
    held[:, 0] = False
    start = planted & ~held
    w = lock_weights(planted, release_frames)
    foot = wrot[:, :, ankle]  # (B, T, L, 4)
    heel = wpos[:, :, ankle]
    foot_fixed = quat.mul(
        _rotvec_quat(_held(_foot_turn(legs, foot, contact), held, start) * w[..., None]), foot
    )
    wrot_fixed = wrot.copy()
    wrot_fixed[:, :, ankle] = foot_fixed
    points = contact_points(legs, wrot_fixed, wpos)  # (B, T, L, 2, 3) heel and toe
    on_toe = contact[..., TOE][..., None]
    anchor = np.where(on_toe, points[..., TOE, :], points[..., 0, :])
    before = _shift(points)
    anchor_before = np.where(on_toe, before[..., TOE, :], before[..., 0, :])
    offset = _held(anchor - anchor_before, held, start) * w[..., None]
    size = np.linalg.norm(offset, axis=-1, keepdims=True)
    cap = MAX_OFFSET * legs.length[:, None]
    offset = offset * np.minimum(1.0, cap / np.maximum(size, 1e-12))
    target = heel + offset
    half = max(1, int(round(DROP_SECONDS * g.fps)))
    drop = np.minimum(
        pelvis_drop(wpos[:, :, hip], target, legs.length, half), MAX_DROP * legs.scale
    )
    return _reach(g, legs, pos, rot, target, foot_fixed, drop, w, (wrot, wpos))


def _reach(
    g: MotionGraph, legs: Legs, pos, rot, target, foot_fixed, drop, w, world=None
) -> np.ndarray:
    """Local rotations (..., J, 4) with each leg's ankle on `target` (..., L, 3) by the IK and
    its foot at world rotation `foot_fixed` (..., L, 4), the pelvis lowered by `drop` (...)
    (`pos` (..., J, 3) changed in place); legs whose weight `w` (..., L) is 0 keep their pose
    unless the pelvis moved. world: the poses' FK (rotations, positions) if already known."""
    sk = g.skeleton
    hip, knee, ankle = legs.chains.T
    if drop.any() or world is None:
        pos[..., sk.pelvis, 1] -= drop
        world = forward_kinematics(sk, pos, rot)
    wrot, wpos = world
    pole = quat.mul_vec(wrot[..., sk.pelvis, :], g.forward)[..., None, :]
    new_hip, new_knee = two_bone_ik(
        wpos[..., hip, :],
        wpos[..., knee, :],
        wpos[..., ankle, :],
        target,
        wrot[..., hip, :],
        wrot[..., knee, :],
        np.broadcast_to(pole, target.shape),
    )
    parent = wrot[..., sk.parents[hip], :]
    on = ((w > 0) | (drop > 0)[..., None])[..., None]  # a lowered pelvis moves every leg
    out = rot.astype(float, copy=True)
    out[..., hip, :] = np.where(on, quat.mul(quat.inv(parent), new_hip), rot[..., hip, :])
    out[..., knee, :] = np.where(on, quat.mul(quat.inv(new_hip), new_knee), rot[..., knee, :])
    out[..., ankle, :] = np.where(on, quat.mul(quat.inv(new_knee), foot_fixed), rot[..., ankle, :])
    return out


class OnlineLock:
    """lock_feet one frame at a time, for a live view: the same holds, but each release runs
    its full RELEASE_SECONDS (the next contact is not known yet), a contact that starts during a
    release holds the foot where it is, and the pelvis drop follows what the frame needs at a
    bounded rate (MAX_DROP per DROP_SECONDS) instead of a centred window."""

    def __init__(self, g: MotionGraph, legs: Legs | None = None):
        self.g = g
        self.legs = find_legs(g.skeleton) if legs is None else legs
        self.release = max(1, int(round(RELEASE_SECONDS * g.fps)))
        self.rate = MAX_DROP * self.legs.scale / max(1.0, DROP_SECONDS * g.fps)
        self.reset()

    def reset(self) -> None:
        """Forget every contact: the next frame starts unlocked."""
        self.state = None

    def step(self, frame: int, positions: np.ndarray, rotations: np.ndarray, contact=None):
        """Locked local positions (J, 3) and rotations (J, 4) of stored frame `frame` played
        as `positions`, `rotations` (graph.walk.place_frames of one frame), meters; contact
        (L, 2): its contacts when not the stored frame's."""
        contact = self.g.contacts()[int(frame)] if contact is None else np.asarray(contact)
        rot = np.asarray(rotations, dtype=float)
        pos = np.array(positions, dtype=float)
        legs = self.legs
        if legs.n_legs == 0 or contact.shape[0] == 0:
            return pos, rot
        wrot, wpos = forward_kinematics(self.g.skeleton, pos, rot)
        ankle = legs.chains[:, 2]
        foot, heel = wrot[ankle], wpos[ankle]
        planted = contact.any(axis=-1)
        st = self.state
        if st is None:
            n = legs.n_legs
            st = self.state = {
                "planted": np.zeros(n, dtype=bool),
                "since": np.full(n, np.inf),
                "offset": np.zeros((n, 3)),
                "turn": np.zeros((n, 3)),
                "foot": foot,
                "points": contact_points(legs, wrot, wpos),
                "drop": 0.0,
            }
        held = planted & st["planted"]
        start = planted & ~st["planted"]
        w_before = 1.0 - _smoothstep(st["since"] / self.release)
        st["offset"] = np.where(start[:, None], w_before[:, None] * st["offset"], st["offset"])
        st["turn"] = np.where(start[:, None], w_before[:, None] * st["turn"], st["turn"])
        step = _foot_turn(legs, np.stack([st["foot"], foot])[None], contact[None, None])[0, 1]
        st["turn"] = np.where(held[:, None], st["turn"] - step, st["turn"])
        st["since"] = np.where(planted, 0.0, st["since"] + 1.0)
        w = 1.0 - _smoothstep(st["since"] / self.release)
        foot_fixed = quat.mul(_rotvec_quat(st["turn"] * w[:, None]), foot)
        fixed = wrot.copy()
        fixed[ankle] = foot_fixed
        points = contact_points(legs, fixed, wpos)
        on_toe = contact[:, TOE][:, None]
        anchor = np.where(on_toe, points[:, TOE], points[:, 0])
        before = np.where(on_toe, st["points"][:, TOE], st["points"][:, 0])
        st["offset"] = np.where(held[:, None], st["offset"] - (anchor - before), st["offset"])
        st.update(planted=planted, foot=foot, points=points)
        offset = st["offset"] * w[:, None]
        size = np.linalg.norm(offset, axis=-1, keepdims=True)
        cap = MAX_OFFSET * legs.length[:, None]
        target = heel + offset * np.minimum(1.0, cap / np.maximum(size, 1e-12))
        need = pelvis_drop(wpos[None, None, legs.chains[:, 0]], target[None, None], legs.length, 0)
        want = min(float(need[0, 0]), MAX_DROP * legs.scale)
        st["drop"] += float(np.clip(want - st["drop"], -self.rate, self.rate))
        drop = np.array(st["drop"])
        return pos, _reach(self.g, legs, pos, rot, target, foot_fixed, drop, w, (wrot, wpos))
