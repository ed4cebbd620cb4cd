"""Hidden Markov models with the hmmlearn interface on the hrc C++ kernel.

The work time at an SKT is modelled by an HMM (paper 000 §III.C). Parameters are fitted
by hmmlearn; these classes evaluate a fitted model — likelihood, Viterbi decoding,
posteriors, forward filtering and an online filter that takes one observation at a time
in O(N²) — with results equal to hmmlearn's on the same model.

Examples
--------
>>> import numpy as np
>>> from hrc_cpp.fitting.hmm import CategoricalHmm
>>> model = CategoricalHmm(
...     startprob=[0.6, 0.4],
...     transmat=[[0.7, 0.3], [0.4, 0.6]],
...     emissionprob=[[0.5, 0.4, 0.1], [0.1, 0.3, 0.6]],
... )
>>> logprob, states = model.decode(np.array([[0], [1], [2]]))
>>> round(float(np.exp(logprob)), 5), states.tolist()
(0.01512, [0, 0, 1])
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import numpy.typing as npt

from hrc_cpp import InputError
from hrc_cpp._core import estimation as _est

__all__ = ["CategoricalHmm", "GaussianHmm"]

ArrayLike = npt.ArrayLike


def _split(n: int, lengths: Sequence[int] | None) -> list[tuple[int, int]]:
    if lengths is None:
        return [(0, n)]
    lengths_arr = np.asarray(lengths, dtype=np.int64)
    if lengths_arr.ndim != 1 or np.any(lengths_arr < 1) or int(lengths_arr.sum()) != n:
        raise InputError(
            f"lengths {lengths_arr.tolist()} must be positive and sum to the {n} rows of X"
        )
    ends = np.cumsum(lengths_arr)
    return [(int(e - k), int(e)) for e, k in zip(ends, lengths_arr, strict=True)]


class _BaseHmm:
    """Shared evaluation code: subclasses provide `_log_b(X)` and `online()`."""

    _hmm: Any

    @property
    def n_components(self) -> int:
        """Number of hidden states N."""
        return int(self._hmm.num_states)

    @property
    def startprob_(self) -> np.ndarray:
        """(N) start distribution."""
        return np.array(self._hmm.startprob)

    @property
    def transmat_(self) -> np.ndarray:
        """(N, N) transition matrix."""
        return np.array(self._hmm.transmat)

    def _log_b(self, X: ArrayLike) -> np.ndarray:  # pragma: no cover - abstract
        raise NotImplementedError

    def score(self, X: ArrayLike, lengths: Sequence[int] | None = None) -> float:
        """Log-likelihood of X, summed over its sequences (= hmmlearn ``score``).

        Parameters
        ----------
        X : array, shape (n_samples, n_features)
        lengths : sequence of int, optional
            Lengths of the concatenated sequences in X.

        Returns
        -------
        float
            log p(X) [log -].
        """
        log_b = self._log_b(X)
        return float(
            sum(self._hmm.log_likelihood(log_b[a:b]) for a, b in _split(len(log_b), lengths))
        )

    def decode(
        self, X: ArrayLike, lengths: Sequence[int] | None = None
    ) -> tuple[float, np.ndarray]:
        """Most likely state sequence by Viterbi (= hmmlearn ``decode``).

        Returns
        -------
        logprob : float
            log p(best path, X), summed over sequences.
        states : array of int, shape (n_samples,)
        """
        log_b = self._log_b(X)
        logprob, parts = 0.0, []
        for a, b in _split(len(log_b), lengths):
            lp, states = self._hmm.viterbi(log_b[a:b])
            logprob += lp
            parts.append(np.asarray(states, dtype=np.int64))
        return float(logprob), np.concatenate(parts)

    def predict(self, X: ArrayLike, lengths: Sequence[int] | None = None) -> np.ndarray:
        """Viterbi state sequence (= hmmlearn ``predict``)."""
        return self.decode(X, lengths)[1]

    def predict_proba(self, X: ArrayLike, lengths: Sequence[int] | None = None) -> np.ndarray:
        """Posterior state probabilities by forward-backward (= hmmlearn ``predict_proba``).

        Returns
        -------
        array, shape (n_samples, n_components)
        """
        log_b = self._log_b(X)
        return np.concatenate(
            [self._hmm.posteriors(log_b[a:b]) for a, b in _split(len(log_b), lengths)]
        )

    def filter(self, X: ArrayLike, lengths: Sequence[int] | None = None) -> np.ndarray:
        """Forward-filtered probabilities P(state_t | X_0..X_t).

        Row t equals ``predict_proba(X[:t + 1])[-1]``.

        Returns
        -------
        array, shape (n_samples, n_components)
        """
        log_b = self._log_b(X)
        return np.concatenate(
            [self._hmm.filter(log_b[a:b]) for a, b in _split(len(log_b), lengths)]
        )

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self._hmm!r})"


class GaussianHmm(_BaseHmm):
    """HMM with diagonal-Gaussian emissions (hmmlearn ``GaussianHMM(covariance_type="diag")``).

    Parameters
    ----------
    startprob : array, shape (n_components,)
    transmat : array, shape (n_components, n_components)
    means : array, shape (n_components, n_features)
    covars : array, shape (n_components, n_features)
        Diagonal variances, > 0.

    Examples
    --------
    >>> import numpy as np
    >>> from hrc_cpp.fitting.hmm import GaussianHmm
    >>> model = GaussianHmm([0.5, 0.5], [[0.9, 0.1], [0.1, 0.9]],
    ...                     means=[[0.0], [5.0]], covars=[[1.0], [1.0]])
    >>> model.predict(np.array([[0.1], [4.8], [5.2]])).tolist()
    [0, 1, 1]
    >>> f = model.online()
    >>> p = f.update(np.array([4.9]))
    >>> bool(p[1] > 0.99)
    True
    """

    def __init__(
        self, startprob: ArrayLike, transmat: ArrayLike, means: ArrayLike, covars: ArrayLike
    ) -> None:
        self._hmm = _est.Hmm(
            np.asarray(startprob, dtype=np.float64), np.asarray(transmat, dtype=np.float64)
        )
        self.means_ = np.atleast_2d(np.asarray(means, dtype=np.float64))
        self.covars_ = np.atleast_2d(np.asarray(covars, dtype=np.float64))
        # Validates the emission parameters against the HMM.
        _est.GaussianHmmFilter(self._hmm, self.means_, self.covars_)

    @classmethod
    def from_hmmlearn(cls, model: Any) -> GaussianHmm:
        """From a fitted ``hmmlearn.hmm.GaussianHMM`` with ``covariance_type="diag"``."""
        if getattr(model, "covariance_type", None) != "diag":
            raise InputError(
                f"GaussianHmm.from_hmmlearn needs covariance_type='diag', got "
                f"{getattr(model, 'covariance_type', None)!r}"
            )
        if hasattr(model, "n_features"):
            covars = np.array([np.diag(c) for c in model.covars_])
        else:  # parameters set by hand: hmmlearn keeps the (N, D) diagonal in _covars_
            covars = np.asarray(model._covars_)
        return cls(model.startprob_, model.transmat_, model.means_, covars)

    @property
    def n_features(self) -> int:
        """Number of features D."""
        return int(self.means_.shape[1])

    def _log_b(self, X: ArrayLike) -> np.ndarray:
        X = np.asarray(X, dtype=np.float64)
        if X.ndim == 1 and self.n_features == 1:
            X = X[:, None]
        if X.ndim != 2:
            raise InputError(f"X must be (n_samples, {self.n_features}), got shape {X.shape}")
        return _est.gaussian_log_emission(X, self.means_, self.covars_)

    def online(self) -> Any:
        """A new online filter: ``update(x)`` folds in one observation (D,) or a float.

        Returns
        -------
        hrc_cpp._core.estimation.GaussianHmmFilter
            With ``update``, ``predict``, ``state``, ``log_likelihood``, ``reset``,
            ``count``.
        """
        return _est.GaussianHmmFilter(self._hmm, self.means_, self.covars_)


class CategoricalHmm(_BaseHmm):
    """HMM with categorical emissions (hmmlearn ``CategoricalHMM``).

    Parameters
    ----------
    startprob : array, shape (n_components,)
    transmat : array, shape (n_components, n_components)
    emissionprob : array, shape (n_components, n_features)
        Row-stochastic symbol probabilities; symbols are 0..n_features-1.

    Examples
    --------
    >>> import numpy as np
    >>> from hrc_cpp.fitting.hmm import CategoricalHmm
    >>> model = CategoricalHmm([0.6, 0.4], [[0.7, 0.3], [0.4, 0.6]],
    ...                        [[0.5, 0.4, 0.1], [0.1, 0.3, 0.6]])
    >>> f = model.online()
    >>> for symbol in (0, 1, 2):
    ...     p = f.update(symbol)
    >>> round(float(np.exp(f.log_likelihood())), 5)
    0.03628
    """

    def __init__(self, startprob: ArrayLike, transmat: ArrayLike, emissionprob: ArrayLike) -> None:
        self._hmm = _est.Hmm(
            np.asarray(startprob, dtype=np.float64), np.asarray(transmat, dtype=np.float64)
        )
        self.emissionprob_ = np.asarray(emissionprob, dtype=np.float64)
        _est.CategoricalHmmFilter(self._hmm, self.emissionprob_)

    @classmethod
    def from_hmmlearn(cls, model: Any) -> CategoricalHmm:
        """From a fitted ``hmmlearn.hmm.CategoricalHMM``."""
        return cls(model.startprob_, model.transmat_, model.emissionprob_)

    @property
    def n_features(self) -> int:
        """Number of symbols M."""
        return int(self.emissionprob_.shape[1])

    def _log_b(self, X: ArrayLike) -> np.ndarray:
        X = np.asarray(X)
        if X.ndim == 2 and X.shape[1] == 1:
            X = X[:, 0]
        if X.ndim != 1:
            raise InputError(f"X must be (n_samples, 1) symbols, got shape {X.shape}")
        if X.dtype.kind == "f":
            if not np.all(np.isfinite(X)) or np.any(X != np.round(X)):
                raise InputError("X must hold integer symbols; found NaN, inf or fractions")
        elif X.dtype.kind not in "iub":
            raise InputError(f"X must hold integer symbols, got dtype {X.dtype}")
        if X.size and (X.min() < 0 or X.max() >= self.n_features):
            raise InputError(
                f"symbols must be in [0, {self.n_features}); got [{X.min()}, {X.max()}]"
            )
        return _est.categorical_log_emission(X.astype(np.int32), self.emissionprob_)

    def online(self) -> Any:
        """A new online filter: ``update(symbol)`` folds in one symbol.

        Returns
        -------
        hrc_cpp._core.estimation.CategoricalHmmFilter
        """
        return _est.CategoricalHmmFilter(self._hmm, self.emissionprob_)
