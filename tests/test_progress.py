"""Progress bars: on stderr when it is a terminal, none when it is not or with --quiet; results
on stdout either way."""

from __future__ import annotations

import fcntl
import os
import pty
import re
import struct
import subprocess
import sys
import termios

import pytest
from conftest import REPO

from control.sim.toy import toy_graph
from graph.io import save_graph

COMMANDS = {
    "build-graph": ["build-graph", "-o", "g.npz"],  # the built-in synthetic clips
    "train": ["train", "toy.npz", "-o", "c.npz", "--states", "3", "--alphas", "4",
              "--workers", "0"],
    "evaluate": ["evaluate", "greedy-path", "--graph", "toy.npz", "--scene", "crate-push",
                 "--frames", "40", "--out-dir", "ev"],
}  # fmt: skip
# At a terminal, also the GIF's bar and the longer commands: in a pipe those run in
# tests/test_outputs_listed.py, tests/test_table1.py and tests/test_heldout.py, which check that
# no bar reaches their stderr.
AT_A_TERMINAL = {
    **COMMANDS,
    "evaluate": [*COMMANDS["evaluate"], "--bvh", "--plot", "--animate"],
    "table1": ["table1", "toy.npz", "-o", "t1", "--seeds", "1", "--budget", "small",
               "--states", "2", "--alphas", "4", "--frames-scale", "0.01", "--workers", "0"],
    "benchmark": ["benchmark", "toy.npz", "-o", "b", "--per-kind", "1", "--kinds", "sentry",
                  "--time-limit", "14", "--plot"],
}  # fmt: skip
BARS = {
    "build-graph": ["distances"],
    "train": ["train full"],
    "evaluate": ["evaluate crate-push", "BVH", "pictures", "crate-push-greedy-path.gif"],
    "table1": ["train", "figure 4"],
    "benchmark": ["scenarios", "benchmark", "pictures"],
}


def _bar(name: str) -> re.Pattern:
    """A tqdm bar named `name` with a total: `name:  40%|`."""
    return re.compile(rf"(^|[\r\n]){re.escape(name)}:\s+\d+%\|")


def _pipeline(argv: list[str], cwd, tty: bool) -> tuple[int, str, str]:
    """(exit code, stdout, stderr) of `python -m pipeline argv`, stderr a terminal or a pipe."""
    env = dict(
        os.environ, PYTHONPATH=os.pathsep.join([str(REPO), os.environ.get("PYTHONPATH", "")])
    )
    cmd = [sys.executable, "-m", "pipeline", *argv]
    if not tty:
        p = subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True, check=False)
        return p.returncode, p.stdout, p.stderr
    master, slave = pty.openpty()
    fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", 24, 100, 0, 0))
    with subprocess.Popen(
        cmd, cwd=cwd, env=env, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=slave
    ) as p:
        os.close(slave)
        err = b""
        while True:  # until the child closes its end (EOF, or EIO on Linux)
            try:
                chunk = os.read(master, 4096)
            except OSError:
                break
            if not chunk:
                break
            err += chunk
        out = p.stdout.read()
    os.close(master)
    return p.returncode, out.decode(), err.decode(errors="replace")


@pytest.fixture
def toy_dir(tmp_path):
    save_graph(tmp_path / "toy.npz", toy_graph())
    return tmp_path


@pytest.mark.parametrize("command", sorted(AT_A_TERMINAL))
def test_a_terminal_gets_a_bar(command, toy_dir):
    code, out, err = _pipeline(AT_A_TERMINAL[command], toy_dir, tty=True)
    assert code == 0, err
    for name in BARS[command]:
        assert _bar(name).search(err), name
        assert not _bar(name).search(out)


@pytest.mark.parametrize("command", sorted(COMMANDS))
def test_a_pipe_gets_no_bar(command, toy_dir):
    code, out, err = _pipeline(COMMANDS[command], toy_dir, tty=False)
    assert code == 0, err
    assert not any(_bar(name).search(err) for name in BARS[command])
    assert "\r" not in err and "%|" not in err
    assert out.strip()  # the results are there all the same


@pytest.mark.parametrize("command", sorted(COMMANDS))
def test_quiet_at_a_terminal_gets_no_bar(command, toy_dir):
    code, out, err = _pipeline([*COMMANDS[command], "--quiet"], toy_dir, tty=True)
    assert code == 0, err
    assert not any(_bar(name).search(err) for name in BARS[command])
    assert "%|" not in err
    assert out.strip()
