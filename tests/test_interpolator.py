"""Eq. 3-4 scattered-data interpolation against hand-computed values; exact at the samples."""

from __future__ import annotations

import numpy as np
import pytest

from control.agent.interpolator import InverseDistanceInterpolator
from mocap.errors import ConfigError

STATES = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]])
ALPHAS = np.array([[1.0, 0.0], [0.0, 2.0], [4.0, 4.0]])


def test_hand_computed_weights():
    eps = 0.5
    q = np.array([0.0, 1.0])
    # ||q - s_i||^2 = 1, 2, 1 -> w = 1/1.5, 1/2.5, 1/1.5
    w = np.array([1 / 1.5, 1 / 2.5, 1 / 1.5])
    want = (w @ ALPHAS) / w.sum()
    got = InverseDistanceInterpolator(eps=eps).fit(STATES, ALPHAS).predict(q)
    np.testing.assert_allclose(got, want)


def test_k_nearest_uses_only_the_nearest_samples():
    eps = 0.5
    q = np.array([0.0, 0.4])
    # squared distances 0.16, 1.16, 1.36: k = 2 keeps samples 0 and 1.
    w = np.array([1 / 0.66, 1 / 1.66])
    want = (w @ ALPHAS[:2]) / w.sum()
    got = InverseDistanceInterpolator(k=2, eps=eps).fit(STATES, ALPHAS).predict(q)
    np.testing.assert_allclose(got, want)


def test_exact_at_every_sample_and_mean_over_duplicates():
    interp = InverseDistanceInterpolator(eps=1e-3).fit(STATES, ALPHAS)
    np.testing.assert_array_equal(interp.predict(STATES), ALPHAS)
    dup = np.vstack([STATES, STATES[:1]])
    alphas = np.vstack([ALPHAS, [[3.0, -2.0]]])
    got = InverseDistanceInterpolator(eps=1e-3).fit(dup, alphas).predict(STATES[0])
    np.testing.assert_allclose(got, [2.0, -1.0])


def test_batched_equals_one_at_a_time_on_binary_states():
    rng = np.random.default_rng(0)
    s = (rng.random((40, 25)) < 0.2).astype(float)
    a = rng.normal(size=(40, 26))
    q = (rng.random((30, 25)) < 0.2).astype(float)
    interp = InverseDistanceInterpolator(k=7).fit(s, a)
    batch = interp.predict(q)
    for i in range(len(q)):
        d2 = ((s - q[i]) ** 2).sum(axis=1)
        keep = d2 <= np.sort(d2)[6]  # ties with the 7th nearest are kept
        w = np.where(keep, 1.0 / (d2 + 1e-6), 0.0)
        if (d2 == 0).any():
            w = (d2 == 0).astype(float)
        np.testing.assert_allclose(batch[i], w @ a / w.sum(), rtol=1e-10)


def test_fit_validates():
    with pytest.raises(ConfigError):
        InverseDistanceInterpolator().fit(np.zeros((0, 2)), np.zeros((0, 3)))
    with pytest.raises(ConfigError):
        InverseDistanceInterpolator().fit(np.zeros((2, 2)), np.zeros((3, 3)))
    with pytest.raises(ConfigError):
        InverseDistanceInterpolator(k=0).fit(STATES, ALPHAS)
    with pytest.raises(ConfigError, match="X has 3 features, but .* expecting 2"):
        InverseDistanceInterpolator().fit(STATES, ALPHAS).predict(np.zeros(3))
    with pytest.raises(ConfigError, match="finite"):
        InverseDistanceInterpolator().fit(STATES, ALPHAS).predict([[np.nan, 0.0]])
    with pytest.raises(ConfigError, match="NaN"):
        InverseDistanceInterpolator().fit(STATES, [[np.nan, 0.0]] * 3)


def test_a_scikit_learn_estimator():
    from sklearn.base import clone
    from sklearn.exceptions import NotFittedError

    est = InverseDistanceInterpolator(k=2, eps=0.5)
    twin = clone(est)
    assert twin is not est and twin.get_params() == {"k": 2, "eps": 0.5}
    assert not hasattr(twin, "states_")
    with pytest.raises(NotFittedError):
        twin.predict(STATES)
    q = np.array([[0.0, 0.4]])
    np.testing.assert_array_equal(
        twin.fit(STATES, ALPHAS).predict(q), est.fit(STATES, ALPHAS).predict(q)
    )
    # One target column given 1-D comes back 1-D; exact at the samples, so R^2 = 1 there.
    flat = InverseDistanceInterpolator().fit(STATES, ALPHAS[:, 1])
    assert flat.predict(STATES).shape == (3,) and flat.score(STATES, ALPHAS[:, 1]) == 1.0


def test_scikit_learn_estimator_checks_pass_where_they_apply():
    from sklearn.utils.estimator_checks import check_estimator

    # A single state (D,) is a query here, as the controller asks for one agent's alpha: the
    # check that 1-D input is refused does not apply.
    skip = {"check_fit2d_predict1d": "a 1-D query is one state (D,)"}
    results = check_estimator(
        InverseDistanceInterpolator(), expected_failed_checks=skip, on_fail=None
    )
    failed = [r["check_name"] for r in results if r["status"] == "failed"]
    assert failed == [] and len(results) > 40
