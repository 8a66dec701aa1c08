"""What the commands write by default in the repository's top folder is ignored by git."""

from __future__ import annotations

import shutil
import subprocess

import pytest
from conftest import REPO

from pipeline.cli import build_parser

# Beside the defaults: files a default output brings with it, and the names the help examples use.
COMPANIONS = [
    "motions.csv",  # ingest's clip table beside motions.npz
    "motions.png",  # ingest's picture
    "controller.ckpt.npz",  # train's checkpoint, kept after an interruption
    "table1-controllers/full-seed0.npz",  # table1's controllers beside graph.npz
    "plots/graph.png",  # build-graph --plot-dir plots/
    "hide.png",  # scene hide -o hide.png
    "session.mp4",  # play --record session.mp4
    "session.gif",
]


def default_outputs() -> list[str]:
    """The default -o / --out-dir of every command, outside docs/ (table1's docs/results is part
    of the repository), as paths in the top folder; a folder as a file inside it."""
    sub = next(a for a in build_parser()._actions if a.dest == "command")
    out = []
    for parser in sub.choices.values():
        for action in parser._actions:
            if action.dest in ("output", "out_dir") and action.default is not None:
                path = str(action.default)
                if not path.startswith("docs/"):
                    out.append(path if action.dest == "output" else f"{path}/index.md")
    return out


NO_GIT = not (REPO / ".git").exists() or not shutil.which("git")


@pytest.mark.skipif(NO_GIT, reason="not a git checkout")
def test_default_outputs_are_ignored():
    paths = default_outputs()
    assert {"graph.npz", "controller.npz", "evaluation/index.md", "demo/index.md"} <= set(paths)
    for path in [*paths, *COMPANIONS]:
        p = subprocess.run(["git", "check-ignore", "--no-index", "-q", path], cwd=REPO, check=False)
        assert p.returncode == 0, f"{path} is not in .gitignore"


@pytest.mark.skipif(NO_GIT, reason="not a git checkout")
def test_the_source_is_not_ignored():
    for path in ("pipeline/plots/graph.py", "docs/results/table1.md", "tests/bad_bvh"):
        p = subprocess.run(["git", "check-ignore", "--no-index", "-q", path], cwd=REPO, check=False)
        assert p.returncode == 1, f"{path} is ignored"
