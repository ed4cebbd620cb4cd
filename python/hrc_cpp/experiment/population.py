"""Simulated subjects for the study of paper 000 §VI: worker profiles drawn from
distributions around the shipped ones.

A subject is a shipped *temperament* (``skilled``, ``average`` or ``slow``) with its own
pace, camera noise, reproducibility, error rate, attention (how often a wrong robot action
is noticed) and typing (how often the typed task number is wrong) drawn around it, and some of
the three failure causes the paper found (§VI.B, "three main reasons why the robot failed"):

- ``small_skt`` (cause 1, "confirmed by eight subjects"): reproducible demonstrations give
  small SKTs, then the work drifts away from where they were fitted;
- ``close_skts`` (cause 2, three subjects): reaches pass over, and rests linger at, a
  neighbouring station, so its SKT is accessed falsely;
- ``late_error`` (cause 3, two subjects): redone visits last longer than the human-error
  threshold and look like real work.

A cause is taken from the shipped profile of that name: the fields in which it differs from
``average`` move from the subject's value toward the cause profile's value by a drawn
severity in (0, 1]. The paper's prevalences (8, 3 and 2 of 10 subjects) fix how many
subjects carry each cause; which ones is drawn. Nothing here decides who achieves more:
that comes out of the simulated tasks and is what the k-means grouping then finds.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from hrc_cpp import InputError
from hrc_cpp._core import sim

#: Temperaments and their shares of the population.
TEMPERAMENTS = {"skilled": 0.3, "average": 0.5, "slow": 0.2}
#: Failure causes (shipped profile names) and their prevalence in the paper (§VI.B).
CAUSES = {"small_skt": 0.8, "close_skts": 0.3, "late_error": 0.2}
#: Severity of a cause is drawn uniformly from this range [-].
SEVERITY = (0.3, 1.0)

# sd of ln(factor) of each person-to-person variation.
PACE_SPREAD = 0.12  # one factor on hand speed and every dwell median
NOISE_SPREAD = 0.2  # wrist_noise
REPRODUCIBILITY_SPREAD = 0.25  # station_offset, visit_scatter
ERROR_SPREAD = 0.3  # error_rate
NOTICE_LOGIT_SPREAD = 0.5  # notice_prob and mistype_prob, on the logit scale

_DWELLS = ("dwell_ws1", "dwell_ws2_small", "dwell_ws2_large", "dwell_place")


@dataclass(frozen=True)
class Subject:
    """One simulated subject.

    Attributes
    ----------
    index : int
        Position in the population (fixes its task seeds).
    name : str
        ``S01``, ``S02``, ...
    temperament : str
        The shipped profile it is drawn around.
    causes : dict of str to float
        Failure cause -> severity in (0, 1].
    fields : dict of str to float
        Every profile field (``sim.WorkerProfile.to_map`` keys) of this subject.
    """

    index: int
    name: str
    temperament: str
    causes: dict[str, float] = field(default_factory=dict)
    fields: dict[str, float] = field(default_factory=dict)

    def profile_kv(self, demo_tasks: int) -> dict[str, str]:
        """The table ``sim.parse_profile`` / ``RunConfig.profile`` takes; ``demo_tasks``
        tells the worker when the demonstrations end (cause 1 drifts after them)."""
        kv = {"base": self.temperament, "name": self.name}
        kv.update({k: repr(float(v)) for k, v in sorted(self.fields.items())})
        kv["demo_tasks"] = str(int(demo_tasks))
        return kv

    def cause_text(self) -> str:
        return ", ".join(f"{c} {s:.2f}" for c, s in self.causes.items()) or "-"


def _shipped() -> dict[str, dict[str, float]]:
    return {name: dict(p.to_map()) for name, p in sim.profiles().items()}


def cause_fields(cause: str, shipped: dict[str, dict[str, float]] | None = None) -> list[str]:
    """The profile fields a failure cause changes: where its shipped profile differs from
    ``average``."""
    shipped = shipped or _shipped()
    if cause not in shipped:
        raise InputError(f"no shipped profile '{cause}'; failure causes: {', '.join(CAUSES)}")
    avg = shipped["average"]
    return sorted(k for k, v in shipped[cause].items() if v != avg[k])


def _shift_logit(p: float, shift: float) -> float:
    p = min(max(p, 1e-3), 1 - 1e-3)
    return 1.0 / (1.0 + math.exp(-(math.log(p / (1 - p)) + shift)))


def _cause_counts(n: int) -> dict[str, int]:
    # Every cause at least once from three subjects on, else by prevalence.
    return {c: max(1 if n >= 3 else 0, round(p * n)) for c, p in CAUSES.items()}


def draw(n: int, seed: int) -> list[Subject]:
    """``n`` subjects drawn with seed ``seed`` (the same pair always gives the same ones).

    Raises ``InputError`` when ``n`` < 1.
    """
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise InputError(f"a study needs at least 1 subject, got {n!r}")
    shipped = _shipped()
    rng = np.random.default_rng([int(seed), 0x5EED])
    names = list(TEMPERAMENTS)
    shares = np.array([TEMPERAMENTS[t] for t in names])
    temperaments = rng.choice(names, size=n, p=shares / shares.sum())
    carriers = {
        c: set(rng.choice(n, size=k, replace=False).tolist()) for c, k in _cause_counts(n).items()
    }
    subjects = []
    for i in range(n):
        temperament = str(temperaments[i])
        f = dict(shipped[temperament])
        pace = math.exp(rng.normal(0.0, PACE_SPREAD))
        f["hand_speed"] *= pace
        for d in _DWELLS:
            f[f"{d}.median"] /= pace
        f["wrist_noise"] *= math.exp(rng.normal(0.0, NOISE_SPREAD))
        repro = math.exp(rng.normal(0.0, REPRODUCIBILITY_SPREAD))
        f["station_offset"] *= repro
        f["visit_scatter"] *= repro
        f["error_rate"] = min(0.5, f["error_rate"] * math.exp(rng.normal(0.0, ERROR_SPREAD)))
        for key in ("notice_prob", "mistype_prob"):
            shift = rng.normal(0.0, NOTICE_LOGIT_SPREAD)  # drawn always: stable streams
            if key in f:  # mistype_prob: the worker's typing, in builds that model it
                f[key] = _shift_logit(f[key], shift)
        causes = {}
        for cause in CAUSES:
            severity = float(rng.uniform(*SEVERITY))  # drawn for everyone: stable streams
            if i not in carriers[cause]:
                continue
            causes[cause] = severity
            for k in cause_fields(cause, shipped):
                f[k] = (1.0 - severity) * f[k] + severity * shipped[cause][k]
        f.pop("demo_tasks", None)  # set by the protocol
        subjects.append(Subject(i, f"S{i + 1:02d}", temperament, causes, f))
    return subjects
