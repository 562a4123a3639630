"""The dilemma questionnaire's screen: ask, fit, and hand the result to the card screen.

Each question shows two people, each described by the domain's own labels of
the conditions that activate the dispositions in question ("travelling with
pets" against "elderly"), and asks who should go first at the contended
resource, with "about equal" allowed. The answers so far travel in the form
itself (a hidden field, checked on every post), so the robot keeps no
questionnaire state and a user can go back and forth freely. When the
questionnaire stops (settled, the 30-answer budget, or the user's "show my
cards"), the fitted grades open the card screen as a draft: nothing is saved
until the user saves the cards, through the same SHACL path as any profile.
Answers that contradict each other (A before B, B before C, C before A) are
shown with a way to answer each of them again.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any
from urllib.parse import urlencode

from fastapi import APIRouter
from fastapi.responses import HTMLResponse, RedirectResponse, Response

from ._catalog import translate
from ._dilemmas import Dilemmas
from ._kit import Paired, PairedDep, PostedDep
from ._profile import place_or_default
from ._questionnaire import Answer, Question, cycles, next_question

__all__ = ["decode_answers", "encode_answers", "router"]

_MAX_SIDE = 12  # a person in a dilemma carries at most this many dispositions


def encode_answers(answers: Sequence[Answer]) -> str:
    """``0.3_5_1~...``: left items, right items, choice; what the hidden field carries."""
    return "~".join(f"{'.'.join(map(str, a.question.left))}_"
                    f"{'.'.join(map(str, a.question.right))}_{a.choice}" for a in answers)


def _side(text: str, n: int) -> tuple[int, ...] | None:
    parts = text.split(".") if text else []
    if not parts or len(parts) > _MAX_SIDE or not all(p.isdigit() and int(p) < n
                                                        for p in parts):
        return None
    return tuple(sorted(int(p) for p in parts))


def decode_answers(text: str, n: int, budget: int) -> list[Answer]:
    """The answers of a hidden field; anything malformed or beyond the budget is dropped."""
    out: list[Answer] = []
    for chunk in text.split("~")[:budget] if text else []:
        fields = chunk.split("_")
        if len(fields) != 3 or fields[2] not in ("1", "0", "-1"):
            continue
        left, right = _side(fields[0], n), _side(fields[1], n)
        if left is None or right is None or left == right:
            continue
        question = Question(left, right)
        if all(a.question != question for a in out):
            out.append(Answer(question, int(fields[2])))
    return out


def _contradictions(dilemmas: Dilemmas, answers: list[Answer], lang: str
                    ) -> list[list[dict[str, Any]]]:  # Any: template values
    """Each cycle of the answers (A before B, B before C, C before A), step by step."""
    out = []
    for loop in cycles(answers):
        steps = []
        for answer in loop:
            left = dilemmas.person(answer.question.left, lang)
            right = dilemmas.person(answer.question.right, lang)
            key = ("ask.step.equal" if answer.choice == 0 else "ask.step.first")
            first, then = (left, right) if answer.choice >= 0 else (right, left)
            steps.append({"text": translate(key, lang, first=first, then=then),
                          "index": answers.index(answer)})
        out.append(steps)
    return out


def _page(user: Paired, ci: int, answers: list[Answer],
          question: Question | None) -> HTMLResponse:
    """The question (or none left), the answers so far and their contradictions."""
    dilemmas, lang = user.kit.dilemmas, user.lang
    return user.render(
        "ask.html", screen="profile", ci=ci, place=user.kit.terms.context_classes[ci],
        answers=encode_answers(answers), count=len(answers),
        budget=dilemmas.model().budget, question=question,
        left=dilemmas.person(question.left, lang) if question else "",
        right=dilemmas.person(question.right, lang) if question else "",
        contradictions=_contradictions(dilemmas, answers, lang),
        question_code=encode_answers([Answer(question, 0)]) if question else "")


def _cards(user: Paired, ci: int, answers: list[Answer]) -> Response:
    """The fitted grades as a draft on the card screen of place ``ci`` (nothing saved)."""
    draft = user.kit.dilemmas.draft(answers)
    values = ",".join(str(draft[i]) if i in draft else ""
                      for i in range(len(user.kit.terms.dispositions)))
    query = urlencode({"c": ci, "draft": values, "answered": len(answers)})
    return RedirectResponse(f"/app/profile?{query}", status_code=303)


router = APIRouter()


@router.get("/profile/ask")
def ask_first(user: PairedDep, c: str = "") -> HTMLResponse:
    """The questionnaire's first question for place ``c``."""
    ci = place_or_default(user.kit, c)
    return _page(user, ci, [], next_question(user.kit.dilemmas.model(), []))


@router.post("/profile/ask")
async def ask_next(user: PostedDep) -> Response:
    """An answer (or "answer again", or "show my cards"): the next question, or the cards."""
    form, dilemmas = user.form, user.kit.dilemmas
    ci = place_or_default(user.kit, form.get("c"))
    model = dilemmas.model()
    n = len(dilemmas.items)
    answers = decode_answers(str(form.get("answers") or ""), n, model.budget)
    revise = str(form.get("revise") or "")
    if revise.isdigit() and int(revise) < len(answers):
        # Answer that question again: drop the old answer and ask it now.
        again = answers.pop(int(revise)).question
        return _page(user, ci, answers, again)
    choice = str(form.get("choice") or "")
    asked = decode_answers(f"{form.get('question') or ''}", n, 1)
    if choice in ("1", "0", "-1") and asked and len(answers) < model.budget:
        question = asked[0].question
        answers = [a for a in answers if a.question != question]
        answers.append(Answer(question, int(choice)))
    if choice == "stop":
        return _cards(user, ci, answers)
    following = next_question(model, answers)
    if following is None and not cycles(answers):
        return _cards(user, ci, answers)
    return _page(user, ci, answers, following)
