"""The dilemma questionnaire: which question to ask next, and the grades the answers imply.

Pure (numbers in, numbers out: no RDF, no I/O), so its properties are tested
directly. A question is a dilemma between two people, each a bag of the
dispositions their conditions activate ("a person travelling with a pet, or
an elderly person?"); the answer is which one should go first, or "about
equal".

The model is a Bradley–Terry model whose log-strength is linear in the
grade, with a person's strength the sum of their grades and ties handled by
a threshold (Rao–Kupper): P(left first) = σ((Δ − θ)/τ), P(right first) =
σ((−Δ − θ)/τ), "about equal" the rest, where Δ is the left person's grades
minus the right person's. Why not the plain Bradley–Terry of ``choix``: the
engine weighs an offer by the *sum* of the grades its conditions activate
(docs/semantics.md), so the strength of a person must add up over their
conditions, answers may be ties, and the grades must land on the domain's
own integer scale rather than on a log scale with no origin. For one
disposition against another and no ties the two models order the items
alike (``tests/app/test_app_questionnaire.py`` checks this against ``choix``).

The fit is the maximum a posteriori grades under a Gaussian prior (the mean
of the domain's encounter users when the app has them, else the middle of
the scale), bounded to the scale; its Laplace approximation gives each
question's predicted answer, and the next question is the one whose answer
is least certain (largest entropy). It stops when every question it could
ask has a predicted answer of at least ``SETTLED`` probability, or after
``budget`` answers. Decisions the robot will face (the encounters' offers
against the user's own status) can be added to the candidate questions, so
the questionnaire also asks about what the robot will actually decide.
"""

from __future__ import annotations

import contextlib
import functools
from collections.abc import Sequence
from dataclasses import dataclass, field
from itertools import combinations
from typing import TYPE_CHECKING

if TYPE_CHECKING:  # imported where a model is solved: every agent mounts the app (issue 20)
    import numpy as np
    from threadpoolctl import ThreadpoolController

__all__ = [
    "BUDGET",
    "SETTLED",
    "Answer",
    "Model",
    "Question",
    "cycles",
    "fit",
    "grades",
    "next_question",
    "predicted",
]

#: At most this many answers (the issue's bound: a user answers 30 dilemmas at most).
BUDGET = 30
#: A question whose most likely answer has at least this probability is not asked.
SETTLED = 0.9
_THETA = 0.5  # grades are integers: a difference of at least 1 is a preference
_TAU = 0.2  # how sharply answers follow the grades (people answer near-deterministically)
_PRIOR_SD = 1.6
#: A decision the robot will face counts this much more than a one-against-one question of
#: the same uncertainty: its answer settles an outcome directly (benchmarks/bench_questionnaire.py
#: measures both kinds: the median number of answers falls from 13 to 6 on the personas).
_DECISION_WEIGHT = 2.0


@dataclass(frozen=True)
class Question:
    """Who should go first: a person with the ``left`` dispositions, or one with ``right``?

    Each side is a sorted tuple of item indices (a disposition activated
    twice appears twice).
    """

    left: tuple[int, ...]
    right: tuple[int, ...]

    def vector(self, n: int) -> np.ndarray:
        import numpy as np
        out = np.zeros(n)
        for i in self.left:
            out[i] += 1
        for i in self.right:
            out[i] -= 1
        return out

    @property
    def single(self) -> bool:
        return len(self.left) == 1 and len(self.right) == 1


@dataclass(frozen=True)
class Answer:
    """``choice`` +1: the left person first; -1: the right one; 0: about equal."""

    question: Question
    choice: int


@dataclass(frozen=True)
class Model:
    """What the questionnaire knows before any answer: items, scale, prior, decisions."""

    n: int
    scale: tuple[int, int] = (0, 5)
    prior: tuple[float, ...] | None = None
    decisions: tuple[Question, ...] = ()
    budget: int = BUDGET
    _pool: list[Question] = field(default_factory=list, init=False, repr=False, compare=False)

    def mean(self) -> np.ndarray:
        import numpy as np
        low, high = self.scale
        if self.prior is not None:
            clipped: np.ndarray = np.clip(np.asarray(self.prior, float), low, high)
            return clipped
        return np.full(self.n, (low + high) / 2)

    def pool(self) -> list[Question]:
        """Every question it may ask: each pair of items, then the decisions."""
        if not self._pool:
            self._pool.extend(Question((i,), (j,)) for i, j in combinations(range(self.n), 2))
            seen = set(self._pool)
            for q in self.decisions:
                if q.left != q.right and q not in seen:
                    seen.add(q)
                    self._pool.append(q)
        return self._pool


def _objective(g: np.ndarray, rows: np.ndarray, choices: np.ndarray, mean: np.ndarray
               ) -> tuple[float, np.ndarray]:
    import numpy as np
    from scipy.special import expit
    prior = ((g - mean) ** 2).sum() / (2 * _PRIOR_SD**2)
    grad = (g - mean) / _PRIOR_SD**2
    if len(rows):
        delta = rows @ g
        u = (delta - _THETA) / _TAU
        v = (-delta - _THETA) / _TAU
        pu, pv = expit(u), expit(v)
        p = np.where(choices > 0, pu, np.where(choices < 0, pv, 1 - pu - pv))
        p = np.maximum(p, 1e-12)
        # d p / d delta, per answer kind
        du = pu * (1 - pu) / _TAU
        dv = -pv * (1 - pv) / _TAU
        dp = np.where(choices > 0, du, np.where(choices < 0, dv, -du - dv))
        prior -= np.log(p).sum()
        grad = grad - rows.T @ (dp / p)
    return float(prior), grad


@functools.cache
def _blas() -> ThreadpoolController:
    from threadpoolctl import ThreadpoolController

    return ThreadpoolController()  # finds the loaded BLAS libraries once, not per answer


def _one_blas_thread() -> contextlib.AbstractContextManager[object]:
    """BLAS on one thread while a fit runs.

    A fit is a few dozen variables: OpenBLAS splitting its small products over
    the cores costs more than it saves, and on a robot whose cores are busy
    with other work a 30-answer questionnaire took 7.5 s of fits instead of
    1.2 s (load 8). Limited per call, not by an environment variable set at
    import, so the rest of the process keeps its own setting.
    """
    limited: contextlib.AbstractContextManager[object] = _blas().limit(limits=1,
                                                                        user_api="blas")
    return limited


def fit(model: Model, answers: Sequence[Answer]) -> tuple[np.ndarray, np.ndarray]:
    """The MAP grades (continuous, within the scale) and their Laplace covariance."""
    import numpy as np
    from scipy.optimize import minimize
    from scipy.special import expit
    low, high = model.scale
    mean = model.mean()
    rows = np.array([a.question.vector(model.n) for a in answers]).reshape(len(answers), model.n)
    choices = np.array([a.choice for a in answers], dtype=float)
    with _one_blas_thread():
        result = minimize(_objective, mean.copy(), args=(rows, choices, mean), jac=True,
                          method="L-BFGS-B", bounds=[(low, high)] * model.n)
    g = result.x
    # Laplace: the prior's precision plus each answer's curvature at the fit.
    precision = np.eye(model.n) / _PRIOR_SD**2
    if len(rows):
        step = 1e-4
        for row, choice in zip(rows, choices, strict=True):
            delta = float(row @ g)
            def nll(d: float, c: float = choice) -> float:
                pu, pv = expit((d - _THETA) / _TAU), expit((-d - _THETA) / _TAU)
                p = pu if c > 0 else pv if c < 0 else 1 - pu - pv
                return -float(np.log(max(p, 1e-12)))
            curvature = (nll(delta + step) - 2 * nll(delta) + nll(delta - step)) / step**2
            precision += max(curvature, 1e-3) * np.outer(row, row)
    return g, np.linalg.inv(precision)


def predicted(question: Question, g: np.ndarray, cov: np.ndarray) -> tuple[float, float, float]:
    """P(left first), P(about equal), P(right first) under the fitted model."""
    import numpy as np
    from scipy.special import expit
    row = question.vector(len(g))
    mu = float(row @ g)
    spread = float(np.sqrt(row @ cov @ row + _TAU**2))
    left = float(expit((mu - _THETA) / spread * 1.7))  # logistic ≈ normal CDF
    right = float(expit((-mu - _THETA) / spread * 1.7))
    return left, max(0.0, 1 - left - right), right


def _entropy(p: tuple[float, float, float]) -> float:
    import numpy as np
    return -sum(x * np.log(x) for x in p if x > 0)


def next_question(model: Model, answers: Sequence[Answer]) -> Question | None:
    """The question whose answer the model is least sure of; ``None`` when settled or done."""
    if len(answers) >= model.budget:
        return None
    g, cov = fit(model, answers)
    asked = {a.question for a in answers}
    best, best_entropy = None, -1.0
    for question in model.pool():
        if question in asked:
            continue
        p = predicted(question, g, cov)
        if max(p) >= SETTLED:
            continue
        entropy = _entropy(p) * (_DECISION_WEIGHT if not question.single else 1.0)
        if entropy > best_entropy + 1e-9:
            best, best_entropy = question, entropy
    return best


def grades(model: Model, answers: Sequence[Answer]) -> tuple[int, ...]:
    """The fitted grades on the domain's integer scale, agreeing with every answer it can.

    The integer profile nearest (in total distance) to the continuous fit
    among those that agree with every answer: plain rounding could tie two
    dispositions the user put apart (2.4 and 2.6 both become 2). When no
    integer profile agrees (contradictory answers, or more strict steps than
    the scale has levels) the fit is rounded.
    """
    import numpy as np
    from scipy.optimize import Bounds, LinearConstraint, milp
    low, high = model.scale
    g, _ = fit(model, answers)
    rounded = tuple(int(x) for x in np.clip(np.rint(g), low, high))
    if not answers:
        return rounded
    n = model.n
    # Variables: n integer grades, then n continuous distances |grade - fit|.
    cost = np.concatenate([np.zeros(n), np.ones(n)])
    eye = np.eye(n)
    rows = [np.hstack([eye, -eye]), np.hstack([-eye, -eye])]
    lower = [np.full(n, -np.inf), np.full(n, -np.inf)]
    upper = [g, -g]
    for answer in answers:
        row = np.concatenate([answer.question.vector(n), np.zeros(n)])
        rows.append(row[None, :])
        if answer.choice > 0:
            lower.append(np.array([1.0]))
            upper.append(np.array([np.inf]))
        elif answer.choice < 0:
            lower.append(np.array([-np.inf]))
            upper.append(np.array([-1.0]))
        else:
            lower.append(np.array([0.0]))
            upper.append(np.array([0.0]))
    constraint = LinearConstraint(np.vstack(rows), np.concatenate(lower), np.concatenate(upper))
    bounds = Bounds(np.concatenate([np.full(n, low), np.zeros(n)]),
                    np.concatenate([np.full(n, high), np.full(n, np.inf)]))
    integrality = np.concatenate([np.ones(n), np.zeros(n)])
    result = milp(cost, constraints=constraint, bounds=bounds, integrality=integrality)
    if result.status != 0 or result.x is None:
        return rounded
    return tuple(int(round(x)) for x in result.x[:n])


def cycles(answers: Sequence[Answer]) -> list[tuple[Answer, ...]]:
    """Answers that contradict each other: A before B, B before C, C before A (or with ties).

    Among one-against-one answers, a cycle of "goes first" relations (an
    "about equal" counting both ways) that contains at least one strict
    preference. Each cycle is returned once, as the answers along it.
    """
    edges: dict[int, list[tuple[int, Answer, bool]]] = {}
    for answer in answers:
        q = answer.question
        if not q.single:
            continue
        a, b = q.left[0], q.right[0]
        if answer.choice > 0:
            edges.setdefault(a, []).append((b, answer, True))
        elif answer.choice < 0:
            edges.setdefault(b, []).append((a, answer, True))
        else:
            edges.setdefault(a, []).append((b, answer, False))
            edges.setdefault(b, []).append((a, answer, False))
    found: list[tuple[Answer, ...]] = []
    seen: set[frozenset[int]] = set()

    def walk(start: int, node: int, path: list[tuple[Answer, bool]], visited: set[int]) -> None:
        for target, answer, strict in edges.get(node, ()):
            if path and answer is path[-1][0]:
                continue  # an "about equal" walked straight back
            step = [*path, (answer, strict)]
            if target == start:
                if any(s for _, s in step):
                    key = frozenset(id(a) for a, _ in step)
                    if key not in seen:
                        seen.add(key)
                        found.append(tuple(a for a, _ in step))
                continue
            if target not in visited and target > start and len(step) < 6:
                walk(start, target, step, visited | {target})

    for start in sorted(edges):
        walk(start, start, [], {start})
    return found
