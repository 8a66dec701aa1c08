"""Eq. 2 goodness and the greedy / softmax choices, against hand-computed values."""

from __future__ import annotations

import numpy as np
import pytest

from control.agent.value import choice_probabilities, goodness, greedy_choice, stochastic_choice
from mocap.errors import ConfigError


def test_goodness_matches_hand_computed_eq2():
    # D = 3 state components: two bins and the enemy bit; P = 4 (last weights the distance).
    alpha = np.array([-2.0, 0.5, -6.0, -1.0])
    s_next = np.array([[1, 0, 0], [0, 1, 1], [0, 0, 0]], dtype=float)
    dist = np.array([1.0, 2.5, 4.0])
    # f_k = sum_i alpha_i s_k[i] + alpha_n d_k
    want = np.array([-2.0 - 1.0, 0.5 - 6.0 - 2.5, -4.0])
    np.testing.assert_allclose(goodness(alpha, s_next, dist), want)


def test_goodness_batched_per_agent_alphas():
    alpha = np.array([[1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0, -1.0]])
    s_next = np.array([[[1, 0, 0], [0, 0, 0]], [[1, 1, 1], [0, 0, 0]]], dtype=float)
    dist = np.array([[3.0, 1.0], [5.0, 2.0]])
    np.testing.assert_allclose(goodness(alpha, s_next, dist), [[1.0, 0.0], [-5.0, -2.0]])


def test_goodness_rejects_wrong_alpha_length():
    with pytest.raises(ConfigError, match="components"):
        goodness(np.zeros(3), np.zeros((2, 3)), np.zeros(2))


def test_greedy_choice_ignores_padding():
    f = np.array([[1.0, 5.0, 2.0], [-3.0, -1.0, 9.0]])
    valid = np.array([[True, True, True], [True, True, False]])
    np.testing.assert_array_equal(greedy_choice(f, valid), [1, 1])


def test_softmax_probabilities_hand_computed():
    f = np.array([0.0, np.log(3.0), 7.0])
    valid = np.array([True, True, False])
    p = choice_probabilities(f, 1.0, valid)
    np.testing.assert_allclose(p, [0.25, 0.75, 0.0])
    # Temperature 2: exp(f / 2) -> 1 : sqrt(3).
    p2 = choice_probabilities(f, 2.0, valid)
    np.testing.assert_allclose(p2, np.array([1.0, np.sqrt(3.0), 0]) / (1 + np.sqrt(3.0)))
    # Shift invariant, also for negative goodness (where the paper's f / sum f breaks down).
    np.testing.assert_allclose(choice_probabilities(f - 100.0, 1.0, valid), p)


def test_stochastic_choice_follows_the_softmax_and_never_picks_padding():
    rng = np.random.default_rng(3)
    f = np.tile(np.array([0.0, np.log(3.0), 50.0]), (20000, 1))
    valid = np.tile(np.array([True, True, False]), (20000, 1))
    k = stochastic_choice(f, 1.0, rng.random(20000), valid)
    assert k.max() <= 1
    assert abs(np.mean(k == 1) - 0.75) < 0.015
    # Inverse CDF: u below the first cumulative probability picks 0, above picks 1.
    np.testing.assert_array_equal(
        stochastic_choice(f[:3], 1.0, np.array([0.2, 0.26, 0.999999]), valid[:3]), [0, 1, 1]
    )


def test_temperature_must_be_positive():
    with pytest.raises(ConfigError):
        choice_probabilities(np.zeros(2), 0.0)
