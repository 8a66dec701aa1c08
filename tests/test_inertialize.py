"""Inertialized transitions: a cut to the target whose offset from the source decays by a
critically damped spring, gone by the frame after the window; built beside Kovar's blend."""

from __future__ import annotations

import numpy as np
import pytest

from graph.blend import Inertialize, KovarBlend, inertialize_frames, spring_decay
from graph.build import build_graph
from graph.quality import transition_quality
from mocap import quat
from mocap.synth import synth_clips


def test_spring_decay_starts_at_the_offset_and_ends_at_zero():
    k, h = 10, 3.0
    wx, wv = spring_decay(k, h)
    assert wx[0] == 1.0 and wv[0] == 0.0  # the first frame is the source's own
    # Against the closed form x(t) = exp(-y t) (x0 + (v0 + y x0) t) less its value at t = k
    # faded in (checked at one frame by hand): y = 2 ln 2 / h.
    y = 2 * np.log(2) / h
    t = 4
    fade = (t / k) ** 2 * (3 - 2 * t / k)
    assert wx[t] == pytest.approx(
        np.exp(-y * t) * (1 + y * t) - np.exp(-y * k) * (1 + y * k) * fade
    )
    assert wv[t] == pytest.approx(np.exp(-y * t) * t - np.exp(-y * k) * k * fade)
    # Decaying all the way, and continuing to exactly 0 at frame k (the next edge's first).
    assert np.all(np.diff(wx) < 0) and 0 < wx[-1] < 0.03
    wx1, _ = spring_decay(k + 1, h)
    assert np.all(wx1 >= 0)


def test_inertialized_frames_leave_the_source_and_settle_on_the_target():
    k, j = 10, 3
    src_pos = np.zeros((k, j, 3))
    dst_pos = np.ones((k, j, 3))
    src_rot = np.broadcast_to(quat.identity(), (k, j, 4)).copy()
    dst_rot = np.broadcast_to(quat.from_axis_angle(np.array([0.0, 1, 0]), 0.5), (k, j, 4)).copy()
    pos, rot = inertialize_frames(src_pos, src_rot, dst_pos, dst_rot, 3.0)
    np.testing.assert_allclose(pos[0], src_pos[0], atol=1e-12)  # no jump at the cut
    np.testing.assert_allclose(rot[0], src_rot[0], atol=1e-12)
    wx, _ = spring_decay(k, 3.0)
    np.testing.assert_allclose(pos[:, 0, 0], 1.0 - wx)  # the offset decays, no velocity here
    angle = 2 * np.arccos(np.clip(rot[:, 0, 0], -1, 1))  # about +Y, from 0 toward 0.5 rad
    np.testing.assert_allclose(angle, 0.5 * (1.0 - wx), atol=1e-9)


def test_a_graph_with_inertialized_transitions():
    clips = synth_clips(seed=0)
    kovar = build_graph(clips, transition=KovarBlend()).graph
    inert = build_graph(clips, transition=Inertialize()).graph
    assert inert.info["inertialized"] == 1.0 and kovar.info["inertialized"] == 0.0

    # The same transitions but those either build drops for jumping (graph.build's rule); of
    # those both keep, only the frames after the departure frame differ.
    def keyed(g):
        tr = np.flatnonzero(g.edge_kind == 1)
        src, dst = g.edge_src[tr], g.edge_dst[tr]
        keys = np.stack([g.node_clip[src], g.node_frame[src], g.node_clip[dst], g.node_frame[dst]])
        return {tuple(key): e for key, e in zip(keys.T.tolist(), tr, strict=True)}

    a, b = keyed(kovar), keyed(inert)
    both = sorted(set(a) & set(b))
    dropped = kovar.info["dropped_jumpy"] + inert.info["dropped_jumpy"]
    assert len(set(a) ^ set(b)) <= dropped and len(both) >= 0.9 * len(a)
    ka = kovar.edge_start[[a[key] for key in both]]
    kb = inert.edge_start[[b[key] for key in both]]
    np.testing.assert_array_equal(inert.positions[kb], kovar.positions[ka])
    assert not np.allclose(inert.positions[kb + 5], kovar.positions[ka + 5])
    q = transition_quality(inert)
    assert q["transition_jump_max"] <= q["natural_jump_max"]
