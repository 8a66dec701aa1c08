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
from sklearn.base import BaseEstimator, RegressorMixin
from sklearn.exceptions import NotFittedError
from sklearn.utils.validation import check_X_y

from mocap.errors import ConfigError


class InverseDistanceInterpolator(RegressorMixin, BaseEstimator):
    """alpha(s) by inverse squared distance weighting of sample alphas (Eq. 3-4 of the paper).

    A scikit-learn regressor (`get_params`, `clone`, `score`): parameters in __init__,
    `fit(states, alphas)` returns self, `predict` is batched. Fitted: states_ (M, D), alphas_
    (M, P) (P = 1 for a 1-D target, which `predict` then gives back 1-D), n_features_in_ = D.
    """

    def __init__(self, k: int | None = None, eps: float = 1e-6):
        self.k = k
        self.eps = eps

    def fit(self, X: np.ndarray, y: np.ndarray) -> InverseDistanceInterpolator:
        """X: (M, D) sample states; y: (M, P) (or (M,)) their best control parameters."""
        if self.k is not None and not (isinstance(self.k, int | np.integer) and self.k >= 1):
            raise ConfigError(f"k must be a whole number of at least 1, got {self.k}")
        if not (isinstance(self.eps, int | float) and self.eps > 0):
            raise ConfigError(f"eps must be positive, got {self.eps}")
        try:  # scikit-learn's own checks: 2-D, numeric, finite, one target row per state
            X, y = check_X_y(X, y, multi_output=True, y_numeric=True, dtype=np.float64)
        except ValueError as exc:
            raise ConfigError(f"interpolator samples: {exc}") from None
        self._flat = y.ndim == 1
        self.states_ = X
        self.alphas_ = y.astype(np.float64, copy=False).reshape(len(X), -1)
        self.n_features_in_ = X.shape[1]
        self._sq_norms = np.einsum("md,md->m", X, X)
        # A query within this squared distance of sample i coincides with it (see `weights`).
        self._exact_d2 = 1e-12 * (1.0 + self._sq_norms)
        return self

    def __sklearn_tags__(self):
        tags = super().__sklearn_tags__()
        tags.target_tags.multi_output = True  # alphas (M, P): one regression per component
        return tags

    def weights(self, X: np.ndarray) -> np.ndarray:
        """(Q, M) normalised weights of the samples for query states X (Q, D) (rows sum to 1)."""
        if not hasattr(self, "states_"):
            raise NotFittedError("this interpolator is not fitted yet: call fit(states, alphas)")
        q = np.asarray(X, dtype=float)
        if q.ndim == 1:
            q = q[None, :]
        if q.ndim != 2 or q.shape[1] != self.n_features_in_:
            raise ConfigError(
                f"X has {q.shape[-1]} features, but {type(self).__name__} is expecting "
                f"{self.n_features_in_} features as input (state components)"
            )
        if not np.isfinite(q).all():
            raise ConfigError("interpolator query states must be finite (no NaN or inf)")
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

    def predict(self, X: np.ndarray) -> np.ndarray:
        """Control parameters (Q, P) for query states X (Q, D) (or (P,) for one state (D,))."""
        q = np.asarray(X, dtype=float)
        out = self.weights(q) @ self.alphas_  # Eq. 3
        if self._flat:
            out = out[:, 0]
        return out[0] if q.ndim == 1 else out
