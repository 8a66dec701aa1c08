"""Procedural gait clips (stand, walk, run, turns) on a built-in humanoid, so every command runs
without downloaded motion capture.

How a clip is made (all arrays over frames, no per-frame loop):
1. Time profiles: speed envelope s(t) in [0, 1] (0 = standing), walk-to-run blend g(t),
   heading h(t).
2. A gait phase phi(t) = integral of the stride frequency; footstep k (left when k is even) starts
   its stance at phase k/2 and holds it for a duty fraction beta (walk 0.6: double support;
   run 0.36: flight phase). Each footstep is planted where the planned path is when the pelvis
   passes over it, half a step width to its side, and stays there: the foot rolls heel -> flat
   -> heel off about fixed contact points (heel, then toe joint), so it does not slide.
3. The pelvis path runs through the footsteps (PCHIP in phase) and sways toward the stance foot.
   Its height is the soft minimum of a nominal height (with the gait's bob) and the heights at
   which each leg still reaches its foot, smoothed from below, so legs never overstretch.
4. A second pass raises each heel as far as its leg needs in the push-off (the knee flexes into
   toe-off instead of snapping); the swing is a quintic that leaves with the body's velocity.
5. Legs by analytic two-bone IK toward the ankle targets, knees toward the foot's forward
   direction; spine counter-rotates, arms counter-swing, head keeps facing the heading.
Everything that moves scales with the speed envelope or the length of the step, so the clips pass
continuously through the standing pose: a walk that starts or stops shares frames with standing,
and runs start and end as walks, which gives a motion graph its cross-clip transitions.

Conventions: meters, seconds, Y up, the character faces +Z at heading 0, its left is +X. Heading
grows from +Z toward +X, so a left turn is a positive heading change (+90 deg for turn-left).
"""

from __future__ import annotations

import os
import shutil
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.interpolate import PchipInterpolator
from scipy.ndimage import minimum_filter1d

from . import quat
from .errors import SkulkError
from .skeleton import Clip, Skeleton
from .writer import write_bvh

GENERATOR_VERSION = 6  # bump when the clips change: the cache folder name carries it
SYNTH_UNIT = "m"  # synthetic BVH files are written in meters (Blender imports them as-is)

_ROT = ("Zrotation", "Xrotation", "Yrotation")
_ROOT = ("Xposition", "Yposition", "Zposition") + _ROT

# name, parent, offset (m). Depth-first order, left side at +X.
_JOINTS = [
    ("Hips", None, (0.0, 1.0, 0.0)),
    ("Spine", "Hips", (0.0, 0.10, -0.01)),
    ("Chest", "Spine", (0.0, 0.16, 0.0)),
    ("Neck", "Chest", (0.0, 0.22, 0.01)),
    ("Head", "Neck", (0.0, 0.09, 0.01)),
    ("LeftShoulder", "Chest", (0.03, 0.18, 0.0)),
    ("LeftArm", "LeftShoulder", (0.15, 0.0, 0.0)),
    ("LeftForeArm", "LeftArm", (0.29, 0.0, 0.0)),
    ("LeftHand", "LeftForeArm", (0.25, 0.0, 0.0)),
    ("RightShoulder", "Chest", (-0.03, 0.18, 0.0)),
    ("RightArm", "RightShoulder", (-0.15, 0.0, 0.0)),
    ("RightForeArm", "RightArm", (-0.29, 0.0, 0.0)),
    ("RightHand", "RightForeArm", (-0.25, 0.0, 0.0)),
    ("LeftUpLeg", "Hips", (0.09, -0.06, 0.0)),
    ("LeftLeg", "LeftUpLeg", (0.0, -0.43, 0.0)),
    ("LeftFoot", "LeftLeg", (0.0, -0.43, 0.0)),
    ("LeftToe", "LeftFoot", (0.0, -0.055, 0.13)),
    ("RightUpLeg", "Hips", (-0.09, -0.06, 0.0)),
    ("RightLeg", "RightUpLeg", (0.0, -0.43, 0.0)),
    ("RightFoot", "RightLeg", (0.0, -0.43, 0.0)),
    ("RightToe", "RightFoot", (0.0, -0.055, 0.13)),
]
_END_SITES = [
    ("Head", (0.0, 0.21, 0.0)),
    ("LeftHand", (0.17, 0.0, 0.0)),
    ("RightHand", (-0.17, 0.0, 0.0)),
    ("LeftToe", (0.0, 0.0, 0.06)),
    ("RightToe", (0.0, 0.0, 0.06)),
]

THIGH = 0.43
SHIN = 0.43
ANKLE_HEIGHT = 0.08  # ankle above the ground with the foot flat (0.43 + 0.43 + 0.08 + 0.06 = 1.0)
HEEL_BACK = 0.06  # heel contact behind the ankle
BALL_FORWARD = 0.13  # ball of the foot (toe joint) ahead of the ankle
TOE_DROP = 0.055  # toe joint below the ankle (it sits 2.5 cm above the ground)
# Hip-ankle distance as a fraction of the leg's length: standing (knees ~7 deg) and the most a
# gait may use (knees ~4 deg); the IK never stretches past 0.9999.
STAND_REACH = 0.9975
GAIT_REACH = 0.9995
WALK_DUTY = 0.6  # fraction of a stride a foot is on the ground
RUN_DUTY = 0.36
MAX_HEEL_UP = np.radians(60.0)  # steepest foot pitch at push-off
SMOOTH_S = 0.07  # the pelvis height is smoothed over +-this many seconds
CARRY = 0.7  # fraction of the body velocity the foot leaves the ground with
TOE_OFF_REACH = 0.955  # hip-ankle distance / leg length at toe-off (knee ~35 deg)
STAND_WIDTH = 0.10  # half the distance between the feet when standing, m
# Where in its stance (fraction) a footstep is under the pelvis.
OVER_WALK = 0.4
OVER_RUN = 0.45


def humanoid() -> Skeleton:
    """The built-in 21-joint humanoid: Y up, facing +Z, T-pose at rest, 1.75 m tall standing."""
    names = tuple(n for n, _, _ in _JOINTS)
    parents = np.array([-1 if p is None else names.index(p) for _, p, _ in _JOINTS])
    return Skeleton(
        names=names,
        parents=parents,
        offsets=np.array([o for _, _, o in _JOINTS], dtype=float),
        channels=tuple(_ROOT if p is None else _ROT for _, p, _ in _JOINTS),
        end_sites=np.array([names.index(n) for n, _ in _END_SITES]),
        end_offsets=np.array([o for _, o in _END_SITES], dtype=float),
    )


@dataclass(frozen=True)
class GaitStyle:
    """Per-clip variation of the gait (drawn from the seed)."""

    walk_speed: float = 1.3  # m/s
    run_speed: float = 3.5  # m/s
    walk_cadence: float = 0.95  # strides/s (two steps)
    run_cadence: float = 1.4  # strides/s
    step_width: float = 0.10  # half the lateral distance between the feet while walking, m
    arm_swing: float = 0.35  # rad, walking
    phase0: float = 0.0  # gait phase at t = 0
    sway_phase: float = 0.0  # idle sway phase, rad


@dataclass(frozen=True)
class Profiles:
    """Time profiles of a clip over the padded time grid t (N,): all (N,)."""

    t: np.ndarray
    s: np.ndarray  # speed envelope: 0 standing, 1 full gait speed
    g: np.ndarray  # walk (0) to run (1)
    heading: np.ndarray  # planned heading, rad


def _duty(g: np.ndarray) -> np.ndarray:
    """Stance fraction of the stride for a walk (g = 0) to run (g = 1) blend."""
    return WALK_DUTY + (RUN_DUTY - WALK_DUTY) * g


def _smoothstep(x: np.ndarray) -> np.ndarray:
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3 - 2 * x)


def _min_jerk(x: np.ndarray) -> np.ndarray:
    x = np.clip(x, 0.0, 1.0)
    return x**3 * (10 - 15 * x + 6 * x * x)


def _ramp(t: np.ndarray, start: float, length: float) -> np.ndarray:
    """0 before `start`, 1 after `start + length`, smooth in between."""
    return _smoothstep((t - start) / max(length, 1e-9))


def _left(h: np.ndarray) -> np.ndarray:
    """Ground unit vector (..., 3) to the character's left at heading h: +X at heading 0."""
    return np.stack([np.cos(h), np.zeros_like(h), -np.sin(h)], axis=-1)


def _forward(h: np.ndarray) -> np.ndarray:
    return np.stack([np.sin(h), np.zeros_like(h), np.cos(h)], axis=-1)


def _rx(a):
    return quat.from_axis_angle(np.array([1.0, 0.0, 0.0]), a)


def _rz(a):
    return quat.from_axis_angle(np.array([0.0, 0.0, 1.0]), a)


def _softmin(values: list[np.ndarray], k: float) -> np.ndarray:
    """Smooth minimum (N,) of curves (N,) each; at most the true minimum, within k log(n) of it."""
    v = np.stack(values)
    m = v.min(axis=0)
    return m - k * np.log(np.sum(np.exp(-(v - m) / k), axis=0))


def _smooth_below(y: np.ndarray, half: int) -> np.ndarray:
    """A smooth curve (N,) that never exceeds y (N,): the running minimum over +-half frames,
    then a Hann-weighted average over the same +-half frames (each value averaged is a minimum
    over a window that contains the output frame, so the average stays below y there)."""
    if half < 1:
        return y
    eroded = minimum_filter1d(y, size=2 * half + 1, mode="nearest")
    kernel = np.hanning(2 * half + 3)[1:-1]
    padded = np.pad(eroded, half, mode="edge")
    return np.convolve(padded, kernel / kernel.sum(), mode="valid")


def _frames_from_vectors(y_axis: np.ndarray, pole: np.ndarray) -> np.ndarray:
    """Rotations (..., 4) mapping local +Y to `y_axis` and local +Z toward `pole`."""
    y = y_axis / np.linalg.norm(y_axis, axis=-1, keepdims=True)
    z = pole - np.sum(pole * y, axis=-1, keepdims=True) * y
    z /= np.linalg.norm(z, axis=-1, keepdims=True)
    x = np.cross(y, z)
    return quat.from_matrix(np.stack([x, y, z], axis=-1))


def _two_bone_ik(hip: np.ndarray, target: np.ndarray, pole: np.ndarray):
    """Knee (..., 3), thigh and shin world rotations (..., 4) reaching `target` from `hip`.

    The knee bends toward `pole` (the foot's forward direction); an unreachable target is pulled
    in along the hip-target line to 0.9999 of the leg's length.
    """
    d = target - hip
    dist = np.linalg.norm(d, axis=-1, keepdims=True)
    reach = 0.9999 * (THIGH + SHIN)
    d = d * np.minimum(1.0, reach / np.maximum(dist, 1e-9))
    dist = np.minimum(dist, reach)
    u = d / dist
    v = pole - np.sum(pole * u, axis=-1, keepdims=True) * u
    v /= np.linalg.norm(v, axis=-1, keepdims=True)
    cos_a = np.clip((THIGH**2 + dist**2 - SHIN**2) / (2 * THIGH * dist), -1.0, 1.0)
    knee = hip + THIGH * (cos_a * u + np.sqrt(1 - cos_a**2) * v)
    ankle = hip + d
    thigh = _frames_from_vectors(hip - knee, pole)
    shin = _frames_from_vectors(knee - ankle, pole)
    return knee, ankle, thigh, shin


@dataclass(frozen=True)
class Footsteps:
    """The footstep plan: footstep k (left when k is even) is on the ground for phases
    [k/2, k/2 + beta_k) with its foot flat at `plant`; all arrays (K,) or (K, 3)."""

    k0: int  # index of the first footstep
    beta: np.ndarray  # stance fraction of the stride
    over: np.ndarray  # phase at which the pelvis passes over the plant
    centre: np.ndarray  # planned path point at that phase (m)
    heading: np.ndarray  # planned heading there (rad)
    plant: np.ndarray  # ground point under the flat ankle (m)
    yaw: np.ndarray  # foot heading (rad)
    width: np.ndarray  # lateral distance of the plant from the path (m)
    g: np.ndarray  # walk-to-run blend at the footstep
    s: np.ndarray  # speed envelope at the footstep
    swing_time: np.ndarray  # seconds from this footstep's toe-off to the next one's heel strike
    toe_off_velocity: np.ndarray  # (K, 3) planned body velocity at toe-off (m/s)


def _footsteps(phi, t_of_phase, profiles: Profiles, style: GaitStyle, path_at) -> Footsteps:
    """Plan footsteps covering the phases phi (N,): each plants where the path will be when the
    pelvis passes over it (early in stance for a walk: the foot lands close and pushes off far
    behind, as people do)."""
    k0 = int(2 * np.floor(phi.min())) - 4
    k = np.arange(k0, int(2 * np.ceil(phi.max())) + 6)
    g_k = np.interp(t_of_phase(k / 2.0), profiles.t, profiles.g)
    beta = _duty(g_k)
    over = k / 2.0 + beta * (OVER_WALK + (OVER_RUN - OVER_WALK) * g_k)
    centre, h_k = path_at(t_of_phase(over))
    s_k = np.interp(t_of_phase(over), profiles.t, profiles.s)
    # Every clip stands with the same stance, so standing poses match across clips.
    walk_width = STAND_WIDTH + (style.step_width - STAND_WIDTH) * s_k
    width = walk_width + (0.05 - walk_width) * g_k
    sign = np.where(k % 2 == 0, 1.0, -1.0)
    plant = centre + (sign * width)[:, None] * _left(h_k)
    yaw = h_k + sign * np.radians(6.0)  # toes turned slightly out
    t_off = t_of_phase(k / 2.0 + beta)
    swing_time = t_of_phase(k / 2.0 + 1.0) - t_off
    dt = 0.01
    velocity = (path_at(t_off + dt)[0] - path_at(t_off - dt)[0]) / (2 * dt)
    return Footsteps(k0, beta, over, centre, h_k, plant, yaw, width, g_k, s_k, swing_time, velocity)


@dataclass(frozen=True)
class FootPlan:
    """Per-footstep foot motion (K,): toe-up pitch at heel strike, heel-up pitch at toe-off (rad),
    end of the heel roll and start of the heel-off (fractions of stance), swing lift (m)."""

    heel_strike: np.ndarray
    toe_off: np.ndarray
    p1: np.ndarray
    p2: np.ndarray
    lift: np.ndarray
    push: np.ndarray  # 0..1: how much of a full push-off this footstep makes (0 when in place)


def _foot_plan(steps: Footsteps, style: GaitStyle) -> FootPlan:
    """Foot pitch and lift of each footstep, scaled by its step length (no roll when in place)."""
    plant, g_k = steps.plant, steps.g
    prev_len = np.linalg.norm(plant - np.roll(plant, 2, axis=0), axis=1)
    next_len = np.linalg.norm(np.roll(plant, -2, axis=0) - plant, axis=1)
    prev_len[:2] = next_len[:2]
    next_len[-2:] = prev_len[-2:]
    nominal = 2 * style.walk_speed / (2 * style.walk_cadence)  # a walking stride, m
    amp_in = np.clip(prev_len / (0.6 * nominal), 0, 1)
    amp_out = np.clip(next_len / (0.6 * nominal), 0, 1)
    return FootPlan(
        heel_strike=np.radians(18.0 + (4.0 - 18.0) * g_k) * amp_in,
        toe_off=np.radians(35.0 + (30.0 - 35.0) * g_k) * amp_out,
        p1=0.15 + (0.08 - 0.15) * g_k,
        p2=0.55 + (0.45 - 0.55) * g_k,
        # Any real step lifts the foot clear: full lift from a fifth of a stride on.
        lift=(0.05 + (0.2 - 0.05) * g_k) * np.clip(next_len / (0.2 * nominal), 0, 1),
        push=amp_out,
    )


@dataclass(frozen=True)
class FootTiming:
    """Where one foot is in its cycle at each frame (N,): the footstep it last planted (`idx`,
    an index into the plan), on the ground or not, progress through stance `p` and swing `w`."""

    idx: np.ndarray
    stance: np.ndarray
    p: np.ndarray
    w: np.ndarray

    @property
    def nxt(self) -> np.ndarray:
        return self.idx + 2


def _foot_timing(phi: np.ndarray, steps: Footsteps, side: int) -> FootTiming:
    rel = phi - 0.5 * side
    cyc = np.floor(rel).astype(int)
    idx = 2 * cyc + side - steps.k0
    u = rel - cyc
    beta = steps.beta[idx]
    return FootTiming(
        idx=idx,
        stance=u < beta,
        p=np.clip(u / beta, 0.0, 1.0),
        w=np.clip((u - beta) / (1.0 - beta), 0.0, 1.0),
    )


def _ball(steps: Footsteps, j: np.ndarray) -> np.ndarray:
    """World position (n, 3) of the toe joint of footsteps j with the foot flat: the pivot of the
    heel-off, so the toes stay flat and still on the ground."""
    up = np.array([0.0, ANKLE_HEIGHT - TOE_DROP, 0.0])
    return steps.plant[j] + BALL_FORWARD * _forward(steps.yaw[j]) + up


def _foot_pose(steps: Footsteps, j: np.ndarray, theta_up: np.ndarray):
    """Ankle position (n, 3) and foot rotation (n, 4) of footsteps j pitched toe-up by theta.

    Toe-up rolls about the heel, heel-up (theta < 0) about the toe joint, so the contact stays put.
    """
    fwd = _forward(steps.yaw[j])
    flat = steps.plant[j] + np.array([0.0, ANKLE_HEIGHT, 0.0])
    heel = steps.plant[j] - HEEL_BACK * fwd
    ball = _ball(steps, j)
    pivot = np.where((theta_up > 0)[:, None], heel, ball)
    yaw_q = quat.from_angle_y(steps.yaw[j])
    rot = quat.mul(yaw_q, _rx(-theta_up))
    ankle = pivot + quat.mul_vec(rot, quat.mul_vec(quat.inv(yaw_q), flat - pivot))
    return ankle, rot


def _stance_pitch(plan: FootPlan, tm: FootTiming) -> np.ndarray:
    """Planned foot pitch (N,) in stance: heel roll, flat, then the heel rising toward toe-off."""
    i, p = tm.idx, tm.p
    heel_off = np.maximum(p - plan.p2[i], 0.0) / (1 - plan.p2[i])
    return np.where(
        p < plan.p1[i],
        plan.heel_strike[i] * (1 - p / plan.p1[i]) ** 2,
        np.where(p < plan.p2[i], 0.0, -plan.toe_off[i] * heel_off**1.5),
    )


def _heel_up_needed(hip: np.ndarray, ball: np.ndarray, yaw: np.ndarray, reach: np.ndarray):
    """Heel-up angle (n,) >= 0 about the ball that brings the ankle within `reach` of the hip.

    In the foot's vertical plane the ankle circles the toe joint at radius r from angle alpha0;
    raising the heel by phi turns it to alpha0 - phi, toward the hip.
    """
    r = np.hypot(BALL_FORWARD, TOE_DROP)
    alpha0 = np.arctan2(TOE_DROP, -BALL_FORWARD)
    d = hip - ball
    hz = np.sum(d * _forward(yaw), axis=-1)
    hy = d[..., 1]
    big_r = np.hypot(hz, hy)
    c = (np.sum(d * d, axis=-1) + r * r - reach**2) / (2 * r)
    alpha = np.arctan2(hy, hz) + np.arccos(np.clip(c / np.maximum(big_r, 1e-9), -1.0, 1.0))
    return np.maximum(alpha0 - alpha, 0.0)


def _feet(phi, steps: Footsteps, plan: FootPlan, hips=None, hip_at_phase=None):
    """Per-frame foot poses, per side (0 left, 1 right): ankle targets (N, 3), foot world
    rotations (N, 4), toe local rotations (N, 4), foot yaw (N,), usable hip-ankle distance (N,).

    Without `hips` (the first pass) heel-off frames report the most permissive ankle (the heel at
    its highest), which bounds the pelvis. With the hips (N, 3) per side and `hip_at_phase`
    (side, phases) -> (n, 3), the heel rises as far as the leg needs: the knee flexes smoothly
    into the push-off instead of snapping at toe-off, and the ball of the foot never slides.
    """
    out = []
    for side in (0, 1):
        tm = _foot_timing(phi, steps, side)
        i, nxt = tm.idx, tm.nxt
        theta_st = _stance_pitch(plan, tm)
        heel_off = tm.stance & (tm.p >= plan.p2[i])
        toe_off = plan.toe_off.copy()
        # Hip-ankle distance the leg may use: the knee flexes into the push-off and the swing.
        flex = (GAIT_REACH - TOE_OFF_REACH) * plan.push[i]
        q = np.clip((tm.p - plan.p2[i]) / (1 - plan.p2[i]), 0, 1)
        reach = np.where(
            tm.stance,
            np.where(heel_off, GAIT_REACH - flex * q**2, GAIT_REACH),
            GAIT_REACH - flex * (1 - _smoothstep(tm.w / 0.3)),
        ) * (THIGH + SHIN)
        if hips is None:
            theta_st = np.where(heel_off, -MAX_HEEL_UP * plan.push[i], theta_st)
            toe_off = MAX_HEEL_UP * plan.push
        else:
            ball = _ball(steps, i)
            target = reach
            need = _heel_up_needed(hips[side], ball, steps.yaw[i], target)
            theta_st = np.where(
                heel_off, -np.clip(np.maximum(-theta_st, need), 0, MAX_HEEL_UP), theta_st
            )
            # Each footstep's toe-off pitch, with the hip where it is at that phase.
            k = np.arange(side, len(steps.beta), 2)
            t_off = (k + steps.k0) / 2.0 + steps.beta[k]
            ball_k = _ball(steps, k)
            reach_k = (GAIT_REACH - (GAIT_REACH - TOE_OFF_REACH) * plan.push[k]) * (THIGH + SHIN)
            need_k = _heel_up_needed(hip_at_phase(side, t_off), ball_k, steps.yaw[k], reach_k)
            toe_off[k] = np.clip(np.maximum(toe_off[k], need_k), 0, MAX_HEEL_UP)
        st_ankle, st_rot = _foot_pose(steps, i, theta_st)
        # Swing: from this footstep's toe-off to the next one's heel strike.
        to_ankle, _ = _foot_pose(steps, i, -toe_off[i])
        hs_ankle, _ = _foot_pose(steps, nxt, plan.heel_strike[nxt])
        # Quintic from toe-off to heel strike: the foot leaves with the body's velocity (so it
        # does not fall behind the hip) and lands at rest, with no jump in acceleration.
        w = tm.w[:, None]
        carry = w - 6 * w**3 + 8 * w**4 - 3 * w**5
        v0 = CARRY * steps.toe_off_velocity[i] * (steps.swing_time[i])[:, None]
        sw_ankle = to_ankle + (hs_ankle - to_ankle) * _min_jerk(w) + v0 * carry
        sw_ankle[:, 1] += plan.lift[i] * np.sin(np.pi * tm.w) ** 0.6
        turn = np.angle(np.exp(1j * (steps.yaw[nxt] - steps.yaw[i])))
        yaw_sw = steps.yaw[i] + turn * _min_jerk(tm.w)
        theta_sw = -toe_off[i] + (plan.heel_strike[nxt] + toe_off[i]) * _smoothstep(tm.w)
        sw_rot = quat.mul(quat.from_angle_y(yaw_sw), _rx(-theta_sw))
        ankle = np.where(tm.stance[:, None], st_ankle, sw_ankle)
        rot = np.where(tm.stance[:, None], st_rot, sw_rot)
        foot_yaw = np.where(tm.stance, steps.yaw[i], yaw_sw)
        # Toes stay flat on the ground while the heel is off, then relax early in the swing.
        toe_swing = -toe_off[i] * (1 - _smoothstep(tm.w / 0.4))
        toe_bend = np.where(tm.stance, np.minimum(theta_st, 0.0), toe_swing)
        out.append((ankle, quat.unroll(rot), _rx(toe_bend), foot_yaw, reach))
    return out


def _gait_clip(name: str, profiles: Profiles, style: GaitStyle, fps: float, pad: int) -> Clip:
    """Generate a clip from time profiles over a padded grid; frames pad:-pad are kept."""
    sk = humanoid()
    t, s, g = profiles.t, profiles.s, profiles.g
    dt = 1.0 / fps
    n = len(t)
    speed = s * (style.walk_speed + (style.run_speed - style.walk_speed) * g)
    cadence = (style.walk_cadence + (style.run_cadence - style.walk_cadence) * g) * (0.6 + 0.4 * s)
    phi = np.concatenate([[0.0], np.cumsum(0.5 * (cadence[1:] + cadence[:-1]) * dt)])
    phi += style.phase0 - phi[pad]  # phase0 at t = 0

    def t_of_phase(ph):
        return np.interp(ph, phi, t)

    h = profiles.heading
    vel = speed[:, None] * _forward(h)
    path = np.concatenate([np.zeros((1, 3)), np.cumsum(0.5 * (vel[1:] + vel[:-1]) * dt, axis=0)])
    path -= path[pad]

    def path_at(tq):
        p = np.stack([np.interp(tq, t, path[:, c]) for c in range(3)], axis=-1)
        return p, np.interp(tq, t, h)

    steps = _footsteps(phi, t_of_phase, profiles, style, path_at)
    plan = _foot_plan(steps, style)
    feet = _feet(phi, steps, plan)  # first pass: bounds for the pelvis height

    # Pelvis: through the footsteps in phase, swaying toward the stance foot.
    sign = np.where((np.arange(len(steps.beta)) + steps.k0) % 2 == 0, 1.0, -1.0)
    # (Scaled by speed: at rest the phase runs on but nothing may move.)
    sway = (0.3 + (0.1 - 0.3) * steps.g) * steps.width * sign * steps.s
    through = steps.centre + sway[:, None] * _left(steps.heading)
    mid_phase = steps.over
    h_k = steps.heading
    root_xz = PchipInterpolator(mid_phase, through, axis=0)(phi)
    root_h = PchipInterpolator(mid_phase, np.unwrap(h_k))(phi)
    # Idle weight shift while standing, fading out with speed.
    idle = (1 - s) * 0.015 * np.sin(2 * np.pi * 0.21 * t + style.sway_phase)
    root_xz = root_xz + idle[:, None] * _left(root_h)

    # Pelvis orientation: heading, yaw toward the swinging leg, drop on the swing side, lean.
    two_pi_phi = 2 * np.pi * phi
    yaw_osc = -s * np.radians(5.0 + (7.0 - 5.0) * g) * np.cos(two_pi_phi)
    roll = s * np.radians(3.0 + (2.0 - 3.0) * g) * np.sin(two_pi_phi)
    roll += (1 - s) * np.radians(1.0) * np.sin(2 * np.pi * 0.21 * t + style.sway_phase)
    lean = s * np.radians(3.0 + (12.0 - 3.0) * g)
    pelvis_rot = quat.mul(quat.mul(quat.from_angle_y(root_h + yaw_osc), _rx(lean)), _rz(roll))

    # Pelvis height: soft minimum of a nominal height and what each leg can reach.
    hip_idx = [sk.index("LeftUpLeg"), sk.index("RightUpLeg")]
    hip_off = [quat.mul_vec(pelvis_rot, sk.offsets[j]) for j in hip_idx]
    stand_h = ANKLE_HEIGHT + STAND_REACH * (THIGH + SHIN) - sk.offsets[hip_idx[0], 1]
    run_mid = 0.5 * _duty(g)
    run_bob = np.cos(4 * np.pi * (phi - run_mid))
    # Walking: highest as the pelvis passes over the stance foot (the legs' reach adds the dip
    # of double support). Running: lowest at mid-stance (phase beta/2 and 0.5 + beta/2).
    walk_bob = np.cos(4 * np.pi * (phi - _duty(g) * OVER_WALK))
    nominal = stand_h - s * ((1 - g) * (0.02 - 0.015 * walk_bob) + g * (0.07 + 0.045 * run_bob))
    nominal -= (1 - s) * 0.001 * (1 + np.sin(2 * np.pi * 0.27 * t))
    limits = [nominal]
    for side in (0, 1):
        ankle, reach = feet[side][0], feet[side][4]
        hip_xz = root_xz + hip_off[side]
        dx = hip_xz[:, [0, 2]] - ankle[:, [0, 2]]
        horiz = np.minimum(np.linalg.norm(dx, axis=1), reach)
        limits.append(ankle[:, 1] - hip_off[side][:, 1] + np.sqrt(reach**2 - horiz**2))
    root = root_xz.copy()
    # The legs' limits are smoothed (the pelvis does not jump when a foot lets go); the nominal
    # height is smooth already and keeps the running bob.
    reach_limit = _smooth_below(np.min(limits[1:], axis=0), int(round(SMOOTH_S * fps)))
    root[:, 1] = _softmin([nominal, reach_limit], 0.002)
    hips = [root + off for off in hip_off]

    def hip_at_phase(side, ph):
        return np.stack([np.interp(ph, phi, hips[side][:, c]) for c in range(3)], axis=-1)

    feet = _feet(phi, steps, plan, hips, hip_at_phase)

    local = {"Hips": pelvis_rot}
    pelvis_world_pos = root

    # Legs.
    for side, prefix in ((0, "Left"), (1, "Right")):
        ankle_target, foot_rot, toe_local, foot_yaw, _ = feet[side]
        hip = pelvis_world_pos + hip_off[side]
        pole = _forward(foot_yaw) + 0.3 * _forward(root_h)
        _, _, thigh, shin = _two_bone_ik(hip, ankle_target, pole)
        thigh, shin = quat.unroll(thigh), quat.unroll(shin)
        local[f"{prefix}UpLeg"] = quat.mul(quat.inv(pelvis_rot), thigh)
        local[f"{prefix}Leg"] = quat.mul(quat.inv(thigh), shin)
        local[f"{prefix}Foot"] = quat.mul(quat.inv(shin), foot_rot)
        local[f"{prefix}Toe"] = toe_local

    # Spine: undo most of the pelvis roll and lean, counter-rotate the shoulders.
    thorax_yaw = s * np.radians(4.0 + (8.0 - 4.0) * g) * np.cos(two_pi_phi)
    spine_yaw = 0.5 * (thorax_yaw - yaw_osc)
    spine_q = quat.mul(quat.from_angle_y(spine_yaw), quat.mul(_rx(-0.4 * lean), _rz(-0.6 * roll)))
    chest_q = quat.mul(quat.from_angle_y(spine_yaw), quat.mul(_rx(-0.2 * lean), _rz(-0.3 * roll)))
    local["Spine"], local["Chest"] = spine_q, chest_q
    chest_world = quat.mul(quat.mul(pelvis_rot, spine_q), chest_q)
    neck_q = _rx(np.full(n, np.radians(-2.0)))
    local["Neck"] = neck_q
    neck_world = quat.mul(chest_world, neck_q)
    # Head: face the heading, level, with a small nod in the gait and idle drift when standing.
    nod = s * np.radians(2.0) * np.cos(2 * two_pi_phi) + (1 - s) * np.radians(2.0) * np.sin(
        2 * np.pi * 0.13 * t + 2 * style.sway_phase
    )
    look = (1 - s) * np.radians(6.0) * np.sin(2 * np.pi * 0.07 * t + style.sway_phase)
    head_world = quat.mul(quat.from_angle_y(root_h + look), _rx(nod + np.radians(3.0) * g * s))
    local["Head"] = quat.mul(quat.inv(neck_world), head_world)

    # Arms: hang 80 deg down from the T-pose, swing against the legs; elbows bend more running.
    swing = s * (style.arm_swing + (0.6 - style.arm_swing) * g) * np.cos(two_pi_phi - 0.3)
    hang = np.radians(80.0)
    idle_arm = (1 - s) * np.radians(2.0) * np.sin(2 * np.pi * 0.21 * t + style.sway_phase)
    elbow_base = np.radians(15.0) + g * s * np.radians(70.0)
    for prefix, sgn in (("Left", 1.0), ("Right", -1.0)):
        a = sgn * swing + np.radians(-4.0) + idle_arm
        local[f"{prefix}Shoulder"] = quat.identity((n,))
        local[f"{prefix}Arm"] = quat.mul(_rx(a), _rz(-sgn * hang))
        bend = elbow_base + np.radians(12.0) * np.maximum(-a, 0.0) * (1 - g)
        local[f"{prefix}ForeArm"] = quat.from_axis_angle(np.array([0.0, 1.0, 0.0]), -sgn * bend)
        local[f"{prefix}Hand"] = _rz(-sgn * np.radians(8.0)) * np.ones((n, 1))

    rotations = np.stack([np.broadcast_to(local[nm], (n, 4)) for nm in sk.names], axis=1)
    rotations = quat.unroll(quat.normalize(rotations), axis=0)
    positions = np.broadcast_to(sk.offsets, (n, sk.n_joints, 3)).copy()
    positions[:, 0] = root
    keep = slice(pad, n - pad)
    return Clip(
        skeleton=sk,
        positions=positions[keep].copy(),
        rotations=rotations[keep].copy(),
        frame_time=1.0 / fps,
        name=name,
        source="",
        source_fps=fps,
    )


def _style(rng: np.random.Generator) -> GaitStyle:
    return GaitStyle(
        walk_speed=1.3 * rng.uniform(0.93, 1.07),
        run_speed=3.5 * rng.uniform(0.94, 1.06),
        walk_cadence=0.95 * rng.uniform(0.95, 1.05),
        run_cadence=1.4 * rng.uniform(0.95, 1.05),
        step_width=rng.uniform(0.09, 0.11),
        arm_swing=rng.uniform(0.3, 0.4),
        phase0=rng.uniform(0.0, 1.0),
        sway_phase=rng.uniform(0.0, 2 * np.pi),
    )


def _grid(duration: float, fps: float, pad_s: float = 2.5) -> tuple[np.ndarray, int]:
    pad = int(round(pad_s * fps))
    frames = int(round(duration * fps)) + 1
    return (np.arange(frames + 2 * pad) - pad) / fps, pad


# Clip plans: kind, count. Each draws its duration and timings from the seed.
_PLAN = [("stand", 2), ("walk", 3), ("run", 2), ("turn-left", 2), ("turn-right", 2)]


def _profiles(kind: str, variant: int, rng: np.random.Generator, fps: float):
    """Time profiles for one clip: returns (Profiles, pad frames)."""
    if kind == "stand":
        t, pad = _grid(rng.uniform(5.0, 7.0), fps)
        z = np.zeros_like(t)
        return Profiles(t, z, z, z + rng.uniform(-0.2, 0.2)), pad
    if kind == "walk":
        duration = rng.uniform(6.0, 8.0)
        t, pad = _grid(duration, fps)
        acc = rng.uniform(1.0, 1.4)
        # variant 0: stand, walk, stand; 1: walking, then stop; 2: stand, then walk on.
        start = 0.5 if variant != 1 else -10.0
        stop = duration - 0.8 - acc if variant != 2 else duration + 10.0
        s = _ramp(t, start, acc) * (1 - _ramp(t, stop, acc))
        z = np.zeros_like(t)
        return Profiles(t, s, z, z + rng.uniform(-0.3, 0.3)), pad
    if kind == "run":
        duration = rng.uniform(6.0, 7.5)
        t, pad = _grid(duration, fps)
        up, down = rng.uniform(0.9, 1.3), rng.uniform(0.9, 1.3)
        g = _ramp(t, 1.0, up) * (1 - _ramp(t, duration - 1.0 - down, down))
        return Profiles(t, np.ones_like(t), g, np.zeros_like(t) + rng.uniform(-0.3, 0.3)), pad
    if kind in ("turn-left", "turn-right"):
        duration = rng.uniform(5.0, 6.5)
        t, pad = _grid(duration, fps)
        turn = np.radians(rng.uniform(85.0, 100.0)) * (1.0 if kind == "turn-left" else -1.0)
        length = rng.uniform(1.4, 2.0)
        # variant 0: walking in, turn, stop and stand; 1: stand, start, turn, walk on.
        if variant == 0:
            begin = 0.3 * (duration - length) + rng.uniform(0.0, 0.2)
            start, stop = -10.0, duration - 0.8 - 1.1
        else:
            begin = 0.6 * (duration - length) + rng.uniform(-0.2, 0.0)
            start, stop = 0.4, duration + 10.0
        h0 = rng.uniform(-0.3, 0.3)
        heading = h0 + turn * _smoothstep((t - begin) / length)
        # Slow down by 12% through the turn.
        slow = _ramp(t, begin - 0.3, 0.6) * (1 - _ramp(t, begin + length, 0.6))
        s = _ramp(t, start, 1.1) * (1 - _ramp(t, stop, 1.1)) * (1 - 0.12 * slow)
        return Profiles(t, s, np.zeros_like(t), heading), pad
    raise ValueError(f"unknown synthetic clip kind {kind!r}")


def synth_clips(seed: int = 0, fps: float = 30.0) -> list[Clip]:
    """The synthetic clip set: 2 stand, 3 walk, 2 run, 2 turn-left, 2 turn-right (30 fps default).

    Names like "synth_walk_000". Deterministic for a seed; clips vary in speed, stride, duration
    (4-8 s) and timing. All share the `humanoid()` skeleton.
    """
    rng = np.random.default_rng(seed)
    clips = []
    for kind, count in _PLAN:
        for variant in range(count):
            sub = np.random.default_rng(rng.integers(2**63))
            profiles, pad = _profiles(kind, variant, sub, fps)
            clips.append(
                _gait_clip(
                    f"synth_{kind.replace('-', '_')}_{variant:03d}", profiles, _style(sub), fps, pad
                )
            )
    return clips


def write_synthetic_clips(
    folder: str | os.PathLike, seed: int = 0, unit: str = SYNTH_UNIT
) -> list[Path]:
    """Write synth_clips(seed) into `folder` as BVH files <name>.bvh (meters unless unit="cm");
    returns the paths in clip order. Each file is written atomically."""
    folder = Path(folder)
    clips = synth_clips(seed)
    return [write_bvh(clip, folder / f"{clip.name}.bvh", unit=unit) for clip in clips]


def cache_root() -> Path:
    """$SKULK_CACHE, else $XDG_CACHE_HOME/skulk, else ~/.cache/skulk."""
    if os.environ.get("SKULK_CACHE"):
        return Path(os.environ["SKULK_CACHE"])
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "skulk"


def default_clips_dir() -> Path:
    """The synthetic clips folder (seed 0), written on first use and reused after.

    <cache>/synthetic-clips/v<GENERATOR_VERSION>: a new generator version writes a new folder. The
    folder is filled under a temporary name and renamed into place, so it is never seen half-written
    (two processes racing both succeed; the loser's copy is discarded).
    """
    target = cache_root() / "synthetic-clips" / f"v{GENERATOR_VERSION}"
    if target.is_dir():
        return target
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
        tmp = Path(tempfile.mkdtemp(prefix=f".{target.name}.", dir=target.parent))
    except OSError as exc:
        raise SkulkError(
            f"{target.parent}: cannot create the synthetic clips cache ({exc.strerror or exc}); "
            "set SKULK_CACHE to a writable folder"
        ) from None
    try:
        write_synthetic_clips(tmp, seed=0)
        try:
            os.rename(tmp, target)
        except OSError:
            if not target.is_dir():
                raise
    finally:
        if tmp.exists():
            shutil.rmtree(tmp, ignore_errors=True)
    return target


__all__ = [
    "GENERATOR_VERSION",
    "SYNTH_UNIT",
    "cache_root",
    "default_clips_dir",
    "humanoid",
    "synth_clips",
    "write_synthetic_clips",
]
