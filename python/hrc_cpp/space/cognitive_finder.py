"""The state-variable finder of paper 001 §V.C: which variables of the state (1) a decision
tree needs to predict the reward and the next values of the variables it chose.

>>> import numpy as np
>>> rng = np.random.default_rng(0)
>>> s = rng.uniform(-1, 1, (600, 4))
>>> a = rng.integers(0, 2, 600)
>>> nxt = s.copy()
>>> nxt[:, 0] = s[:, 0] + np.where(a == 0, 0.1, -0.1)
>>> r = (nxt[:, 0] > 0.5).astype(float)
>>> StateVariableFinder(random_state=0).fit(s, a, r, nxt).selected_
[0]
"""

from __future__ import annotations

import numpy as np
from sklearn.base import BaseEstimator
from sklearn.model_selection import KFold, StratifiedKFold, cross_val_score
from sklearn.tree import DecisionTreeClassifier, DecisionTreeRegressor

from hrc_cpp import InputError


class StateVariableFinder(BaseEstimator):
    """Greedy forward selection of state variables with decision trees (paper 001 §V.C).

    Starting from the reward (a function of the state it is given at), each next value
    is predicted from the chosen variables and the action by a decision tree
    (``DecisionTreeClassifier`` with balanced classes for the reward,
    ``DecisionTreeRegressor`` for next values). While its cross-validated error
    (1 − balanced accuracy, 1 − R²) exceeds the error with all variables by more than
    ``tolerance`` (relative), the variable that lowers it most is added, and its own next
    value becomes a target. The result is a small set of variables that predicts the
    reward and its own future: a Markov state for the task.

    Parameters
    ----------
    tolerance : float
        Accepted excess of the chosen variables' error (1 − score) over the error with
        all variables, relative: 0.1 accepts 10 % more unexplained variance [-].
    min_samples_leaf : int
        Leaf size of the trees.
    cv : int
        Folds of the (shuffled, seeded) cross-validation.
    random_state : int
        Seed of the folds and the trees.

    Attributes
    ----------
    selected_ : list[int]
        Chosen variable indices, in the order they were added.
    scores_ : dict[str, tuple[float, float]]
        Per target: (score with the chosen variables, score with all variables).
    """

    def __init__(
        self,
        tolerance: float = 0.1,
        min_samples_leaf: int = 3,
        cv: int = 5,
        random_state: int = 0,
    ) -> None:
        self.tolerance = tolerance
        self.min_samples_leaf = min_samples_leaf
        self.cv = cv
        self.random_state = random_state

    def _score(self, features: np.ndarray, target: np.ndarray, reward: bool) -> float:
        # The reward is rare (the goal only): a class-balanced classifier scored by
        # balanced accuracy; next values: a regressor scored by R².
        if reward:
            tree = DecisionTreeClassifier(
                min_samples_leaf=self.min_samples_leaf,
                class_weight="balanced",
                random_state=self.random_state,
            )
            folds = StratifiedKFold(self.cv, shuffle=True, random_state=self.random_state)
            scoring = "balanced_accuracy"
        else:
            tree = DecisionTreeRegressor(
                min_samples_leaf=self.min_samples_leaf, random_state=self.random_state
            )
            folds = KFold(self.cv, shuffle=True, random_state=self.random_state)
            scoring = "r2"
        return float(cross_val_score(tree, features, target, cv=folds, scoring=scoring).mean())

    def fit(
        self,
        states: np.ndarray,
        actions: np.ndarray,
        rewards: np.ndarray,
        next_states: np.ndarray,
    ) -> StateVariableFinder:
        """Choose variables from experience: states (N, d), actions (N,), rewards (N,),
        next_states (N, d). Returns self."""
        s = np.asarray(states, dtype=float)
        s2 = np.asarray(next_states, dtype=float)
        a = np.asarray(actions).astype(int).ravel()
        r = np.asarray(rewards, dtype=float).ravel()
        n = s.shape[0] if s.ndim == 2 else 0
        if s.ndim != 2 or s2.shape != s.shape or a.shape != (n,) or r.shape != (n,):
            raise InputError(
                "StateVariableFinder.fit needs states and next_states of one shape (N, d), "
                f"actions and rewards of shape (N,); got {s.shape}, {s2.shape}, {a.shape}, "
                f"{r.shape}"
            )
        if n < 2 * self.cv or not np.all(np.isfinite(s)) or not np.all(np.isfinite(s2)):
            raise InputError(f"need at least {2 * self.cv} finite samples; got {n}")
        if np.ptp(r) == 0.0:
            raise InputError(
                "every reward in the experience is the same: collect experience that "
                "reaches the goal at least a few times"
            )
        one_hot = np.eye(int(a.max()) + 1)[a]

        def features(variables: list[int], is_reward: bool) -> np.ndarray:
            # The reward is given at the state reached: a function of its variables.
            # A next value is predicted from the state before and the action.
            return s2[:, variables] if is_reward else np.hstack([s[:, variables], one_hot])

        selected: list[int] = []
        scores: dict[str, tuple[float, float]] = {}
        targets: list[tuple[str, np.ndarray]] = [("reward", r)]
        while targets:
            name, y = targets.pop(0)
            is_reward = name == "reward"
            all_vars = list(range(s.shape[1]))
            full = self._score(features(all_vars, is_reward), y, is_reward)
            now = (
                self._score(features(selected, is_reward), y, is_reward)
                if selected or not is_reward
                else 0.5  # no variable: chance balanced accuracy
            )
            while 1.0 - now > (1.0 + self.tolerance) * max(1.0 - full, 0.0):
                candidates = [v for v in range(s.shape[1]) if v not in selected]
                if not candidates:
                    break
                gains = [
                    self._score(features(selected + [v], is_reward), y, is_reward)
                    for v in candidates
                ]
                best = int(np.argmax(gains))
                selected.append(candidates[best])
                now = gains[best]
                targets.append((f"next[{candidates[best]}]", s2[:, candidates[best]]))
            scores[name] = (now, full)
        self.selected_ = selected
        self.scores_ = scores
        return self
