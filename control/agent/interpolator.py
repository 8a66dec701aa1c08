"""The scattered-data interpolator of control parameters over states (Eq. 3-4).

    interp = InverseDistanceInterpolator(k=None, eps=1e-6).fit(states, alphas)
    alpha = interp.predict(s)            # (Q, P) for (Q, D), or (P,) for one (D,)

alpha(s) = sum_i w(s, s_i) alpha(s_i) / sum_i w(s, s_i), w = 1 / (||s - s_i||^2 + eps), over the k
nearest samples (all when k is None; samples tied with the k-th nearest are all kept, so the
result does not depend on the order of the samples). With eps > 0 the formula alone is not exact at
a sample (its neighbours keep a weight of order eps); the interpolator is made exact: a query equal
to one or more samples returns the mean alpha of those samples (the eps -> 0 limit of Eq. 3).
States in this project are 0/1 vectors, so exact matches are common and this matters.
"""

from __future__ import annotations

import numpy as np

from mocap.errors import ConfigError


class InverseDistanceInterpolator:
    """alpha(s) by inverse squared distance weighting of sample alphas (Eq. 3-4 of the paper).

    Estimator API: parameters in __init__, `fit(states, alphas)` returns self, `predict` is batched.
    Fitted: states_ (M, D), alphas_ (M, P).
    """

    def __init__(self, k: int | None = None, eps: float = 1e-6):
        self.k = k
        self.eps = eps

    def fit(self, states: np.ndarray, alphas: np.ndarray) -> InverseDistanceInterpolator:
        """states: (M, D) sample states; alphas: (M, P) their best control parameters."""
        states = np.asarray(states, dtype=float)
        alphas = np.asarray(alphas, dtype=float)
        if states.ndim != 2 or alphas.ndim != 2 or states.shape[0] != alphas.shape[0]:
            raise ConfigError(
                f"interpolator needs states (M, D) and alphas (M, P) with one row each, "
                f"got {states.shape} and {alphas.shape}"
            )
        if states.shape[0] == 0:
            raise ConfigError("interpolator needs at least one sample state")
        if not (np.isfinite(states).all() and np.isfinite(alphas).all()):
            raise ConfigError("interpolator samples must be finite")
        if self.k is not None and self.k < 1:
            raise ConfigError(f"k must be at least 1, got {self.k}")
        if not self.eps > 0:
            raise ConfigError(f"eps must be positive, got {self.eps}")
        self.states_ = states
        self.alphas_ = alphas
        self._sq_norms = np.einsum("md,md->m", states, states)
        # A query within this squared distance of sample i coincides with it (see `weights`).
        self._exact_d2 = 1e-12 * (1.0 + self._sq_norms)
        return self

    def weights(self, states: np.ndarray) -> np.ndarray:
        """(Q, M) normalised weights of the samples for query states (Q, D) (rows sum to 1)."""
        q = np.asarray(states, dtype=float)
        if q.ndim == 1:
            q = q[None, :]
        if q.ndim != 2 or q.shape[1] != self.states_.shape[1]:
            raise ConfigError(
                f"state has {q.shape[1]} components, the interpolator {self.states_.shape[1]}"
            )
        # Squared distances as one GEMM: |q|^2 - 2 q.s + |s|^2 (exact for 0/1 states).
        d2 = np.einsum("qd,qd->q", q, q)[:, None] - 2.0 * q @ self.states_.T + self._sq_norms
        np.maximum(d2, 0.0, out=d2)
        w = 1.0 / (d2 + self.eps)  # Eq. 4
        m = self.states_.shape[0]
        if self.k is not None and self.k < m:
            kth = np.partition(d2, self.k - 1, axis=1)[:, self.k - 1 : self.k]
            w = np.where(d2 <= kth, w, 0.0)
        # Exact at a sample: the eps -> 0 limit puts all the weight on the coinciding samples.
        exact = d2 <= self._exact_d2
        if exact.any():
            hit = exact.any(axis=1)
            w[hit] = exact[hit].astype(float)
        return w / w.sum(axis=1, keepdims=True)

    def predict(self, states: np.ndarray) -> np.ndarray:
        """Control parameters (Q, P) for query states (Q, D) (or (P,) for one state (D,))."""
        out = self.weights(states) @ self.alphas_  # Eq. 3
        return out[0] if np.ndim(states) == 1 else out
