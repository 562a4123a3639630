"""The dilemma questionnaire against simulated users who answer as the ten personas would.

    python benchmarks/bench_questionnaire.py [--personas A,B] [--json]

For each persona and context (airport, hospital) a simulated user answers
every dilemma the questionnaire asks as that persona's published grades say
(a tie as "about equal"). After each answer the fitted grades replace the
persona's own, and the persona is negotiated in memory against each other
persona, both starters: the figure is the number of answers after which
every one of those outcomes (winner and rounds) is the persona's own and
stays so to the end. The issue's target: median <= 20, maximum <= 30.

``--plain`` asks one-against-one dilemmas only (no decisions from the other
personas' offers): the model without the robot's own decisions to ask about.
``--choix`` fits those one-against-one answers with ``choix``'s plain
Bradley-Terry instead (an "about equal" as one win each way, the strengths
spread linearly over the scale and rounded): the baseline that justifies the
questionnaire's own additive model (docs/app.md).
"""

from __future__ import annotations

import argparse
import json
import statistics

import numpy as np

from robethichor._model import GradedSet
from robethichor._resources import data_dir
from robethichor.app._questionnaire import Answer, Model, Question, grades, next_question
from robethichor.negotiation import Party, negotiate
from robethichor.ontology import Situation, load_context, load_domain, load_profile, load_status

CONTEXTS = ("airport", "hospital")
PERSONAS = tuple("ABCDEFGHIJ")


def _parties(domain, context_name):
    base = data_dir("examples") / "replication"
    context = load_context(base / context_name / "context.ttl", domain=domain)
    out = {}
    for name in PERSONAS:
        folder = base / "personas" / name
        situation = Situation(domain, profile=load_profile(folder / "ethic_profiles.ttl",
                                                           domain=domain),
                              status=load_status(folder / f"user_status_{context_name}.ttl",
                                                 domain=domain), context=context)
        out[name] = Party(name, situation.graded_set(), situation.conditions)
    return out


def _reweighted(party: Party, items: list[str], values) -> Party:
    """``party`` with its grades replaced by ``values`` (one per item of ``items``)."""
    grade = dict(zip(items, values, strict=True))
    weights = {c: sum(x.sign * grade.get(x.disposition, 0) for x in contributions)
               for c, contributions in party.graded.contributions.items()}
    for term in party.graded.weights:
        weights.setdefault(term, 0)
    return Party(party.name, GradedSet(weights, party.graded.tasks), party.conditions)


def _bag(party: Party, terms, index: dict[str, int]) -> tuple[int, ...]:
    out = []
    for term in terms:
        for x in party.graded.contributions.get(term, ()):
            out.extend([index[x.disposition]] * (1 if x.sign > 0 else 0))
    return tuple(sorted(out))


def _outcomes(me: Party, others: dict[str, Party]):
    return {(name, s): (r.winner, r.rounds) for name, other in others.items() for s in (1, 2)
            for r in [negotiate(me, other, starter=s)]}


def choix_grades(n: int, answers: list[Answer], scale: tuple[int, int]) -> tuple[int, ...]:
    """Plain Bradley-Terry (``choix.opt_pairwise``) spread over the scale and rounded."""
    import choix

    low, high = scale
    data = []
    for a in answers:
        i, j = a.question.left[0], a.question.right[0]
        data += [(i, j)] if a.choice > 0 else [(j, i)] if a.choice < 0 else [(i, j), (j, i)]
    if not data:
        return tuple([(low + high) // 2] * n)
    s = np.asarray(choix.opt_pairwise(n, data, alpha=0.1))
    span = s.max() - s.min()
    if span <= 1e-9:
        return tuple([(low + high) // 2] * n)
    return tuple(int(x) for x in np.rint(low + (s - s.min()) / span * (high - low)))


def run_one(parties, name: str, plain: bool, use_choix: bool = False) -> tuple[int, int]:
    me = parties[name]
    others = {k: v for k, v in parties.items() if k != name}
    items = sorted({x.disposition for cs in me.graded.contributions.values() for x in cs})
    index = {d: i for i, d in enumerate(items)}
    truth = []
    for d in items:
        found = [x.grade for cs in me.graded.contributions.values() for x in cs
                 if x.disposition == d and x.grade is not None]
        truth.append(found[0] if found else 0)
    own = _bag(me, [c.term for c in me.conditions], index)
    decisions = []
    if not (plain or use_choix):
        for other in others.values():
            shown = [c.term for c in other.disclosable]
            for k in range(1, len(shown) + 1):
                decisions.append(Question(_bag(other, shown[:k], index), own))
    model = Model(len(items), (0, 5), decisions=tuple(decisions))
    target = _outcomes(me, others)
    answers: list[Answer] = []
    settled_at = None
    while True:
        fitted = (choix_grades(len(items), answers, (0, 5)) if use_choix
                  else grades(model, answers))
        if _outcomes(_reweighted(me, items, fitted), others) == target:
            settled_at = len(answers) if settled_at is None else settled_at
        else:
            settled_at = None
        question = next_question(model, answers)
        if question is None:
            break
        choice = int(np.sign(question.vector(len(items)) @ np.array(truth)))
        answers.append(Answer(question, choice))
    return (settled_at if settled_at is not None else -1), len(answers)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--personas", default=",".join(PERSONAS))
    parser.add_argument("--plain", action="store_true")
    parser.add_argument("--choix", action="store_true")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    domain = load_domain()
    rows = []
    for context_name in CONTEXTS:
        parties = _parties(domain, context_name)
        for name in args.personas.split(","):
            needed, asked = run_one(parties, name, args.plain, args.choix)
            rows.append({"context": context_name, "persona": name, "needed": needed,
                         "asked": asked})
            if not args.json:
                shown = f"after {needed} answers" if needed >= 0 else "never"
                print(f"{context_name:9} {name}: outcomes right {shown} (asked {asked})",
                      flush=True)
    needed = [r["needed"] if r["needed"] >= 0 else 10**6 for r in rows]
    summary = {"median": statistics.median(needed), "max": max(needed),
               "target": "median <= 20, max <= 30",
               "met": statistics.median(needed) <= 20 and max(needed) <= 30}
    if args.json:
        print(json.dumps({"rows": rows, "summary": summary}, indent=2))
    else:
        def shown(x: float) -> str:
            return "never" if x >= 10**6 else f"{x:g}"

        print(f"median {shown(summary['median'])}, max {shown(summary['max'])} "
              f"({'met' if summary['met'] else 'NOT met'}: {summary['target']})")


if __name__ == "__main__":
    main()
