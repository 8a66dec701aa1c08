"""The goodness of the alternatives at a branch point (Eq. 2) and the choice among them.

Control parameters alpha have P = D + 1 components for a D-component state: alpha_i (i < D)
weights K(c_i, s_{t+1}), which for the paper's unit-vector kernel states c_i is simply the i-th
component of the predicted state, and alpha_n = alpha[D] weights ||y - p||, the distance in meters
from the agent's predicted position (at the look-ahead, 2 s by default) to its current waypoint:

    f = sum_i alpha_i s_{t+1}[i] + alpha_n ||y - p||          # Eq. 2

At run time the controller takes the largest f (`greedy_choice`). While training it chooses at
random with p_k = softmax(f_k / T) (`choice_probabilities`, `stochastic_choice`). The paper divides
each goodness by the sum of all goodnesses, which is only a distribution when every f > 0; f is
negative whenever alpha_n < 0 (heading for the waypoint), so we use the softmax, which is positive,
increasing in f, invariant to a constant shift of f and continuous in alpha, which is what the paper
needs from the stochastic choice (a smooth value function, Baxter & Bartlett 1999). T is in units
of f; with the alphas of control.learn (alpha_n = -1, the other weights of order 1), T = 0.05
makes a 0.1 difference in f (0.1 m of predicted distance) a 1 : e^2 odds ratio.

Alternatives are padded to a fixed width K per decision: `valid (..., K)` marks the real ones.
"""

from __future__ import annotations

import numpy as np

from mocap.errors import ConfigError


def goodness(alpha: np.ndarray, s_next: np.ndarray, distance: np.ndarray) -> np.ndarray:
    """Eq. 2: f (..., K) of K alternatives.

    alpha: (..., D + 1) control parameters of each deciding agent; s_next: (..., K, D) predicted
    states (0/1 components); distance: (..., K) meters from predicted position to the waypoint.
    """
    alpha = np.asarray(alpha, dtype=float)
    s_next = np.asarray(s_next, dtype=float)
    d = s_next.shape[-1]
    if alpha.shape[-1] != d + 1:
        raise ConfigError(
            f"alpha has {alpha.shape[-1]} components, a {d}-component state needs {d + 1}"
        )
    # K(c_i, s_{t+1}) = s_{t+1}[i]: the kernel isolates component i of the predicted state.
    kernel = np.einsum("...kd,...d->...k", s_next, alpha[..., :d])
    return kernel + alpha[..., d, None] * np.asarray(distance, dtype=float)


def _masked(f: np.ndarray, valid: np.ndarray | None) -> np.ndarray:
    f = np.asarray(f, dtype=float)
    if valid is None:
        return f
    return np.where(valid, f, -np.inf)


def greedy_choice(f: np.ndarray, valid: np.ndarray | None = None) -> np.ndarray:
    """(...) index of the largest f (..., K) among the valid alternatives (first one on ties)."""
    return np.argmax(_masked(f, valid), axis=-1)


def choice_probabilities(
    f: np.ndarray, temperature: float, valid: np.ndarray | None = None
) -> np.ndarray:
    """(..., K) softmax(f / T) over the valid alternatives (0 for padding)."""
    if not temperature > 0:
        raise ConfigError(f"temperature must be > 0, got {temperature}")
    z = _masked(f, valid) / temperature
    z = z - z.max(axis=-1, keepdims=True)  # shift-invariant; avoids overflow
    e = np.exp(z)
    return e / e.sum(axis=-1, keepdims=True)


def stochastic_choice(
    f: np.ndarray, temperature: float, u: np.ndarray, valid: np.ndarray | None = None
) -> np.ndarray:
    """(...) alternative drawn from softmax(f / T) by inverse CDF of uniforms u (...) in [0, 1)."""
    p = choice_probabilities(f, temperature, valid)
    cdf = np.cumsum(p, axis=-1)
    idx = (cdf < np.asarray(u)[..., None] * cdf[..., -1:]).sum(axis=-1)
    # Never land on padding, even when rounding leaves the cdf a hair short of u.
    last_valid = (
        p.shape[-1] - 1 if valid is None else p.shape[-1] - 1 - np.argmax(valid[..., ::-1], axis=-1)
    )
    return np.minimum(idx, last_valid)
