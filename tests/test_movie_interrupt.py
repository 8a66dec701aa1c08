"""An interrupted movie leaves no file: not the movie, not its temporary file, also when the
interrupt lands while the GIF is being encoded (Pillow encodes a GIF's frames when it is
closed)."""

from __future__ import annotations

import signal
import time

import numpy as np
import pytest

from pipeline.plots.live import Recorder


def _noise_gif(path, frames: int = 300) -> Recorder:
    """A GIF recorder holding `frames` frames of noise (slow to encode), all taken by its
    writer thread."""
    rec = Recorder(record=path, fps=10.0, gif_every=1)
    rng = np.random.default_rng(0)
    for _ in range(frames):
        rec.add(rng.integers(0, 256, (200, 320, 3), dtype=np.uint8), png=False)
    deadline = time.monotonic() + 60
    while not rec._q.empty() and time.monotonic() < deadline:  # the event: the queue drained
        time.sleep(0.01)
    return rec


def test_a_discarded_gif_leaves_nothing(tmp_path):
    rec = _noise_gif(tmp_path / "run.gif", frames=20)
    assert rec.close(keep=False) is None
    assert list(tmp_path.iterdir()) == []


def test_an_interrupt_while_the_gif_is_encoded_leaves_nothing(tmp_path):
    rec = _noise_gif(tmp_path / "run.gif")

    def interrupt(_signum, _frame):
        raise KeyboardInterrupt

    old = signal.signal(signal.SIGALRM, interrupt)
    try:
        signal.setitimer(signal.ITIMER_REAL, 0.05)  # inside the encoding of 300 noise frames
        with pytest.raises(KeyboardInterrupt):
            rec.close()
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)
    del rec  # the writer's finalizer must not write the frames after all
    assert list(tmp_path.iterdir()) == []


def test_a_kept_gif_holds_every_frame(tmp_path):
    import imageio.v3 as iio

    rec = _noise_gif(tmp_path / "run.gif", frames=12)
    assert rec.close() == tmp_path / "run.gif"
    assert iio.imread(tmp_path / "run.gif", index=None).shape[0] == 12
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.gif"]
