"""Acceptance criteria and adaptive operator selection (the ``alns`` library's shapes).

An acceptance criterion (:class:`Acceptance`) says whether the search moves to a candidate plan;
both here are driven by the iteration count, never the clock, so a run is the same on any
machine:

* :class:`SimulatedAnnealing`: a worse plan is accepted with probability
  ``exp(-(candidate - current) / T)``; ``T`` falls geometrically from ``start`` to ``end``
  over the iteration budget, both given as the relative worsening accepted with probability
  1/2 (``T = worse * reference / ln 2``, the reference being the initial plan's length);
* :class:`RecordToRecord`: accepted when within ``threshold * best`` of the best plan, the
  threshold falling linearly from ``start`` to ``end``.

:class:`RouletteWheel` picks a destroy and a repair operator with probability proportional to
their weights, and after each iteration moves the two weights towards the outcome's score
(new best, better than current, accepted, rejected), ``w = decay * w + (1 - decay) * score``.
"""

from __future__ import annotations

import math
from typing import Protocol

import numpy as np

#: Outcomes of an iteration, the index into the scores.
BEST, BETTER, ACCEPTED, REJECTED = 0, 1, 2, 3


class Acceptance(Protocol):
    def __call__(self, rng: np.random.Generator, best: float, current: float,
                 candidate: float, iteration: int) -> bool:
        """Whether to move to the candidate plan."""


class SimulatedAnnealing:
    def __init__(self, reference: float, iterations: int, start: float = 0.01,
                 end: float = 0.0001):
        scale = max(reference, 1e-9) / math.log(2.0)
        self.t0 = max(start, 1e-12) * scale
        self.t1 = max(min(end, start), 1e-12) * scale
        self.iterations = max(1, int(iterations))

    def temperature(self, iteration: int) -> float:
        frac = min(1.0, iteration / self.iterations)
        return self.t0 * (self.t1 / self.t0) ** frac

    def __call__(self, rng, best, current, candidate, iteration):
        if candidate <= current:
            return True
        return bool(rng.random() < math.exp(-(candidate - current)
                                            / self.temperature(iteration)))


class RecordToRecord:
    def __init__(self, reference: float, iterations: int, start: float = 0.01,
                 end: float = 0.0):
        self.start, self.end = float(start), float(min(end, start))
        self.iterations = max(1, int(iterations))

    def threshold(self, iteration: int) -> float:
        frac = min(1.0, iteration / self.iterations)
        return self.start + (self.end - self.start) * frac

    def __call__(self, rng, best, current, candidate, iteration):
        return candidate <= current or candidate <= best * (1.0 + self.threshold(iteration))


class RouletteWheel:
    """Adaptive weights of the destroy and repair operators (module docstring)."""

    def __init__(self, n_destroy: int, n_repair: int, scores=(25.0, 5.0, 1.0, 0.0),
                 decay: float = 0.8):
        self.scores = tuple(float(s) for s in scores)
        self.decay = float(decay)
        self.destroy = np.ones(n_destroy)
        self.repair = np.ones(n_repair)

    @staticmethod
    def _pick(rng: np.random.Generator, weights: np.ndarray) -> int:
        total = weights.sum()
        if total <= 0:
            return int(rng.integers(weights.size))
        return int(min(np.searchsorted(np.cumsum(weights), rng.random() * total, side="right"),
                       weights.size - 1))

    def select(self, rng: np.random.Generator) -> tuple[int, int]:
        return self._pick(rng, self.destroy), self._pick(rng, self.repair)

    def update(self, d: int, r: int, outcome: int) -> None:
        score = self.scores[outcome]
        self.destroy[d] = self.decay * self.destroy[d] + (1 - self.decay) * score
        self.repair[r] = self.decay * self.repair[r] + (1 - self.decay) * score
        # an operator never starves entirely
        np.maximum(self.destroy, 0.05, out=self.destroy)
        np.maximum(self.repair, 0.05, out=self.repair)
