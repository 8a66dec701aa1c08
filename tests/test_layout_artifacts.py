"""The state layout is one object: `StateSpec.to_dict` / `from_dict`, nested in the training
settings' JSON and one member of the controller artifact; artifacts of the old format versions,
unknown members, malformed settings and checkpoint arrays of the wrong kind are refused."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from control.agent.layout import RING_EDGES, TRAINING_SPEC, StateSpec
from control.learn.checkpoints import CHECKPOINT_KIND, TrainResult
from control.learn.controller import Controller
from control.learn.runner import train
from control.learn.settings import Budget, TrainSettings
from control.sim.simgraph import SimGraph
from control.sim.toy import toy_graph
from mocap.errors import ArtifactError, ConfigError

# Layouts other than the defaults, each with its state length D counted by hand.
ODD = StateSpec("no-enemies", (0.0, 0.75, 3.0), 5, True, ("right", "stop"), True, False, True)
LAYOUTS = [
    (ODD, 2 * 5 + 1 + 1),  # bins, standing bit, contact (no enemy bit, so no patience)
    (StateSpec("no-obstacles", standing=True, patience=True, aware=True, sight_spread=0.3), 3),
    (StateSpec(sectors=3, contact=True, midway=True, sight_margin=0.25), 3 * 3 + 1 + 1),
    (StateSpec(), 3 * 8 + 1),  # the paper's
    (TRAINING_SPEC, 4 * 8 + 4),  # bins, enemy and standing bits, patience, contact
]


def _controller(spec: StateSpec, settings: str = "{}") -> Controller:
    rng = np.random.default_rng(spec.dim)
    states = (rng.random((3, spec.dim)) < 0.5).astype(float)
    return Controller(spec, states, rng.normal(size=(3, spec.dim + 1)), rng.normal(size=3),
                      settings_json=settings)  # fmt: skip


def _raw(path: Path) -> dict[str, np.ndarray]:
    with np.load(path, allow_pickle=False) as z:
        return {k: z[k] for k in z.files}


def _rewrite(path: Path, out: Path, drop: tuple[str, ...] = (), **changes) -> Path:
    data = {k: v for k, v in _raw(path).items() if k not in drop}
    data.update({k: np.asarray(v) for k, v in changes.items()})
    np.savez(out, **data)
    return out


def _refused(load, path: Path, message: str) -> None:
    """`load(path)` raises exactly `{path}: {message}`."""
    with pytest.raises(ArtifactError) as e:
        load(path)
    assert str(e.value) == f"{path}: {message}"


def test_the_training_layout_is_the_project_s():
    assert TrainSettings().spec is TRAINING_SPEC
    assert TRAINING_SPEC == StateSpec(
        "full", (0.0, 0.5, 1.0, 2.0, 4.0), 8, True, ("stop", "left", "right"), True, True, True,
        4, True, 0.0, 0.2, 3.0, 12.0,
    )  # fmt: skip
    assert RING_EDGES == TRAINING_SPEC.ring_edges and TRAINING_SPEC.dim == 36
    assert TRAINING_SPEC.with_mode("no-enemies") == StateSpec(
        "no-enemies", RING_EDGES, 8, True, ("stop", "left", "right"), True, True, True, 4, True,
        0.0, 0.2, 3.0, 12.0,
    )  # fmt: skip


def test_to_dict_is_every_field_in_plain_json_types():
    assert ODD.to_dict() == {
        "mode": "no-enemies",
        "ring_edges": [0.0, 0.75, 3.0],
        "sectors": 5,
        "standing": True,
        "continuations": ["right", "stop"],
        "midway": True,
        "patience": False,
        "contact": True,
        "contact_via": 0,
        "aware": False,
        "sight_margin": 0.0,
        "sight_spread": 0.0,
        "settle": 0.0,
        "crate_memory": 0.0,
    }


@pytest.mark.parametrize("spec, dim", LAYOUTS)
def test_a_layout_round_trips_through_its_dict_settings_and_controller(tmp_path, spec, dim):
    assert spec.dim == dim
    back = StateSpec.from_dict(json.loads(json.dumps(spec.to_dict())))
    assert back == spec and back.dim == dim and back.names == spec.names
    settings = TrainSettings(budget=Budget(3, 2, 5, 1.5), spec=spec, temperature=0.2, seed=7)
    assert TrainSettings.from_json(settings.to_json()) == settings
    ctl = _controller(spec, settings.to_json())
    loaded = Controller.load(ctl.save(tmp_path / "c.npz"))
    assert loaded.spec == spec and loaded.spec.dim == dim
    assert loaded.settings_json == settings.to_json()
    np.testing.assert_array_equal(loaded.states, ctl.states)
    np.testing.assert_array_equal(loaded.alphas, ctl.alphas)
    assert json.loads(str(_raw(tmp_path / "c.npz")["state_spec"])) == spec.to_dict()


def test_settings_json_nests_the_layout_and_names_the_rollout():
    settings = TrainSettings(budget=Budget(3, 2, 5, 1.5), spec=ODD)
    d = json.loads(settings.to_json())
    assert d["spec"] == ODD.to_dict()
    assert d["budget"] == {"states": 3, "configurations": 2, "alphas": 5, "rollout": 1.5}
    fields = {"budget", "spec", "prior", "temperature", "elite", "common_random", "gamma",
              "t0_max", "replan_every", "weights", "scenario", "seed"}  # fmt: skip
    assert set(d) == fields


@pytest.mark.parametrize(
    "change, words",
    [
        (lambda d: d.update(spec=dict(d["spec"], sectors=0)), "state sectors must be >= 1, got 0"),
        (lambda d: d["spec"].pop("aware"), "missing aware"),
        (lambda d: d.update(state="full"), "training settings: unknown state"),
        (lambda d: d.pop("spec"), "training settings: missing spec"),
        (lambda d: d.update(budget=[3, 2, 5]), "budget must be a JSON object, got list"),
        (lambda d: d["budget"].update(horizon=4.0), "unexpected keyword argument 'horizon'"),
        (lambda d: d.update(temperature="hot"), "training settings: "),
    ],
)
def test_malformed_settings_json_is_a_config_error(change, words):
    d = json.loads(TrainSettings().to_json())
    change(d)
    with pytest.raises(ConfigError) as e:
        TrainSettings.from_json(json.dumps(d))
    assert str(e.value).startswith("training settings: ") and words in str(e.value)
    for text in ("{", "[]", "null"):
        with pytest.raises(ConfigError, match="training settings: "):
            TrainSettings.from_json(text)


# --- the controller artifact -----------------------------------------------------------------


@pytest.fixture
def saved(tmp_path) -> Path:
    settings = TrainSettings(budget=Budget(3, 2, 5), spec=ODD)
    return _controller(ODD, settings.to_json()).save(tmp_path / "c.npz")


def test_an_old_version_controller_says_to_retrain(tmp_path, saved):
    old = _rewrite(saved, tmp_path / "old.npz", __format_version__=np.int64(1))
    _refused(
        Controller.load,
        old,
        "controller format version 1, this skulk reads version 4: retrain it with pipeline train",
    )


def test_a_controller_with_an_unknown_or_missing_member_is_refused(tmp_path, saved):
    extra = _rewrite(saved, tmp_path / "x.npz", standing=np.array(True))
    _refused(Controller.load, extra, "controller artifact has unknown members standing")
    less = _rewrite(saved, tmp_path / "y.npz", drop=("state_spec",))
    _refused(Controller.load, less, "controller artifact is missing state_spec")


@pytest.mark.parametrize(
    "settings, message",
    [
        ("{not json", "training settings: Expecting property name enclosed in double quotes"),
        ("[1, 2]", "training settings: must be a JSON object, got list"),
        (json.dumps({"seed": 1}), "training settings: missing budget, spec, prior"),
        (TrainSettings().to_json(), "the state layout is not the one of its training settings"),
    ],
)
def test_a_controller_with_malformed_settings_is_refused(tmp_path, saved, settings, message):
    bad = _rewrite(saved, tmp_path / "bad.npz", settings=np.array(settings))
    with pytest.raises(ArtifactError) as e:
        Controller.load(bad)
    text = str(e.value)
    assert text.startswith(f"{bad}: {message}") and "\n" not in text


def test_a_controller_without_training_settings_loads(tmp_path):
    ctl = Controller.load(_controller(ODD).save(tmp_path / "c.npz"))
    assert ctl.settings_json == "{}" and ctl.spec == ODD


# --- the training checkpoint -----------------------------------------------------------------

SETTINGS = TrainSettings(budget=Budget(4, 2, 8, 1.0), spec=ODD, seed=2)


@pytest.fixture
def checkpoint(tmp_path) -> Path:
    result = TrainResult.empty(SETTINGS, "abc123")
    result.done[1] = True
    result.states[1] = 1.0
    result.scores[1] = result.mean_scores[1] = -5.0
    return result.save_checkpoint(tmp_path / "ck.npz")


def test_a_good_checkpoint_loads(checkpoint):
    back = TrainResult.load_checkpoint(checkpoint, SETTINGS, "abc123")
    assert back.done.tolist() == [False, True, False, False] and back.states.shape == (4, 12)
    np.testing.assert_array_equal(back.states[1], np.ones(12))
    assert back.scores[1] == -5.0 and np.isnan(back.scores[0])


def test_an_old_version_checkpoint_says_what_to_do(tmp_path, checkpoint):
    old = _rewrite(checkpoint, tmp_path / "old.npz", __format_version__=np.int64(1))
    _refused(
        lambda p: TrainResult.load_checkpoint(p, SETTINGS, "abc123"),
        old,
        f"{CHECKPOINT_KIND} format version 1, this skulk reads version 4: remove it "
        "(pipeline train without --resume starts over)",
    )


@pytest.mark.parametrize(
    "change, message",
    [
        ({"states": "abc"}, "'states' must be numbers of shape (4, 12), got <U3 of shape ()"),
        ({"states": np.full((4, 12), "abc")}, "'states' must be numbers of shape (4, 12), got <U3"),
        ({"alphas": np.zeros((4, 12))}, "'alphas' must be numbers of shape (4, 13), got float64"),
        ({"done": np.ones(4)}, "'done' must be true or false of shape (4,), got float64"),
        ({"nodes": np.full(4, 0.5)}, "'nodes' must be whole numbers of shape (4,), got float64"),
        ({"scores": np.full(4, np.nan)}, "'scores' is not finite at finished states"),
        ({"colour": np.array("red")}, "training-checkpoint artifact has unknown members colour"),
    ],
)
def test_a_checkpoint_of_the_right_settings_with_bad_arrays_is_refused(
    tmp_path, checkpoint, change, message
):
    """The fingerprint is valid, so only the arrays' own checks stand between them and --resume."""
    bad = _rewrite(checkpoint, tmp_path / "bad.npz", **change)
    with pytest.raises(ArtifactError) as e:
        TrainResult.load_checkpoint(bad, SETTINGS, "abc123")
    text = str(e.value)
    assert text.startswith(f"{bad}: ") and message in text and "\n" not in text


def test_resume_from_a_checkpoint_with_a_string_for_states_is_one_error(tmp_path):
    sim = SimGraph.from_graph(toy_graph())
    ck = tmp_path / "ck.npz"
    train(sim, SETTINGS, workers=0, checkpoint=ck, stop_after=1)
    bad = _rewrite(ck, ck, states="abc")
    with pytest.raises(ArtifactError, match=r"'states' must be numbers of shape \(4, 12\)"):
        train(sim, SETTINGS, workers=0, checkpoint=bad, resume=True)
