"""The questionnaire's pure core: questions chosen, answers fitted, contradictions found.

Simulated users answer as a known profile says (a tie as "about equal"):
the fitted grades then keep that profile's order, and no run asks more
than its budget whatever the answers.
"""

from __future__ import annotations

import random

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from robethichor.app._questionnaire import (
    BUDGET,
    Answer,
    Model,
    Question,
    cycles,
    fit,
    grades,
    next_question,
)


def _answer(question: Question, truth: tuple[int, ...]) -> Answer:
    return Answer(question, int(np.sign(question.vector(len(truth)) @ np.array(truth))))


def _run(model: Model, truth: tuple[int, ...]) -> list[Answer]:
    answers: list[Answer] = []
    while (question := next_question(model, answers)) is not None:
        answers.append(_answer(question, truth))
    return answers


profiles = st.integers(min_value=2, max_value=6).flatmap(
    lambda n: st.tuples(*[st.integers(min_value=0, max_value=5)] * n))


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(truth=profiles)
def test_consistent_answers_recover_the_order_of_the_grades(truth):
    model = Model(len(truth), (0, 5), budget=60)
    answers = _run(model, truth)
    fitted = grades(model, answers)
    for i in range(len(truth)):
        for j in range(len(truth)):
            assert (truth[i] > truth[j]) == (fitted[i] > fitted[j]), (truth, fitted, i, j)
    assert all(0 <= g <= 5 for g in fitted)
    assert not cycles(answers)


@pytest.mark.slow  # each example runs a whole questionnaire (fits after every answer)
@settings(max_examples=20, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(n=st.integers(min_value=2, max_value=17), seed=st.integers(0, 10**6),
       budget=st.integers(min_value=1, max_value=BUDGET))
def test_no_run_asks_more_than_its_budget_whatever_the_answers(n, seed, budget):
    rng = random.Random(seed)
    model = Model(n, (0, 5), budget=budget)
    answers: list[Answer] = []
    while (question := next_question(model, answers)) is not None:
        answers.append(Answer(question, rng.choice((-1, 0, 1))))
        assert len(answers) <= budget
    assert len(answers) <= budget <= BUDGET
    assert len(grades(model, answers)) == n


def test_the_default_budget_is_thirty():
    assert Model(17).budget == BUDGET == 30


def test_decisions_are_asked_as_dilemmas_between_whole_people():
    # A person with items 0 and 1 against one with item 2, which the pairs alone leave open.
    decision = Question((0, 1), (2,))
    model = Model(3, (0, 5), decisions=(decision,))
    assert decision in model.pool()
    truth = (1, 1, 3)
    answers = _run(model, truth)
    asked = [a.question for a in answers]
    assert decision in asked
    fitted = grades(model, answers)
    assert np.sign(decision.vector(3) @ np.array(fitted)) == np.sign(decision.vector(3) @ truth)


def test_a_cycle_of_answers_is_found_and_a_consistent_set_has_none():
    ab, bc, ca = Question((0,), (1,)), Question((1,), (2,)), Question((0,), (2,))
    loop = [Answer(ab, 1), Answer(bc, 1), Answer(ca, -1)]  # A>B, B>C, C>A
    found = cycles(loop)
    assert len(found) == 1 and set(found[0]) == set(loop)
    assert cycles([Answer(ab, 1), Answer(bc, 1), Answer(ca, 1)]) == []
    # "about equal" both ways and a strict step around: still a contradiction.
    tied = [Answer(ab, 0), Answer(bc, 0), Answer(ca, 1)]
    assert len(cycles(tied)) == 1
    assert cycles([Answer(ab, 0), Answer(bc, 0), Answer(ca, 0)]) == []


def test_the_fit_orders_items_as_choix_bradley_terry_does():
    choix = pytest.importorskip("choix")
    truth = (0, 2, 5, 3, 1)
    data, answers = [], []
    for i in range(len(truth)):
        for j in range(i + 1, len(truth)):
            winner, loser = (i, j) if truth[i] > truth[j] else (j, i)
            data.append((winner, loser))
            answers.append(Answer(Question((i,), (j,)), 1 if winner == i else -1))
    theirs = choix.opt_pairwise(len(truth), data, alpha=0.01)
    ours, _ = fit(Model(len(truth), (0, 5)), answers)
    assert list(np.argsort(theirs)) == list(np.argsort(ours)) == list(np.argsort(truth))


def test_a_fit_runs_blas_on_one_thread_and_leaves_the_process_setting_as_it_was():
    import numpy as np  # loads the BLAS library the fit uses
    from threadpoolctl import threadpool_info, threadpool_limits

    from robethichor.app._questionnaire import _one_blas_thread

    def blas_threads() -> list[int]:
        return [pool["num_threads"] for pool in threadpool_info() if pool["user_api"] == "blas"]

    np.ones((4, 4)) @ np.ones((4, 4))
    assert blas_threads(), "numpy loaded no BLAS library threadpoolctl can see"
    with threadpool_limits(limits=3, user_api="blas"):  # the process's own setting, > 1
        before = blas_threads()
        assert set(before) == {3}
        with _one_blas_thread():
            inside = blas_threads()
        after = blas_threads()
    assert inside == [1] * len(before)
    assert after == before
