"""Exactness of translation: a renamed copy of the bundled ontologies, mapped back exactly.

The test renames every term of the bundled paper, airport, hospital and
replication ontologies into another namespace (programmatically, from the
bundled files), renames the personas' documents the same way, and writes an
SSSOM mapping set of ``skos:exactMatch`` rows between the two. Robot 1 speaks
the bundled vocabulary, robot 2 the renamed one, and both read the other
through the same mapping file. Every persona pair's outcome (winner, rounds,
and the transcript up to renaming) must equal the outcome with one shared
ontology: all 90 airport and all 90 hospital runs (45 pairs, both starters).
Without the mapping, the same runs must report every disclosed condition and
the contended task as not understood, in the JSON translations and in the
explanation.
"""

from __future__ import annotations

import itertools
from pathlib import Path

import pytest
from rdflib import Graph, URIRef

from robethichor._resources import data_dir
from robethichor.negotiation import Party, negotiate
from robethichor.ontology import (
    Situation,
    Translator,
    load_context,
    load_domain,
    load_mappings,
    load_profile,
    load_status,
)
from robethichor.ontology._namespaces import OWL

ROOT = Path(__file__).resolve().parents[2]
PERSONAS = ROOT / "examples" / "replication"
NAMES = "ABCDEFGHIJ"
OLD = "https://w3id.org/robethichor/"
NEW = "https://example.org/renamed/robethichor/"
MODULES = ("paper", "airport", "hospital", "replication")
RENAMED = tuple(OLD + m for m in MODULES)


def _rename(iri: str) -> str:
    for old in RENAMED:
        if iri == old or iri.startswith((old + "#", old + "/")):
            return NEW + iri[len(OLD):]
    return iri


def _renamed_graph(graph: Graph) -> Graph:
    out = Graph()
    for s, p, o in graph:
        if p == OWL.imports:
            continue  # the copy is one file: its modules' imports are inside it
        out.add(tuple(URIRef(_rename(str(t))) if isinstance(t, URIRef) else t
                      for t in (s, p, o)))
    return out


def _renamed_text(path: Path) -> str:
    text = path.read_text(encoding="utf-8")
    for module in MODULES:
        text = text.replace(f"<{OLD}{module}#>", f"<{NEW}{module}#>")
    return text


@pytest.fixture(scope="module")
def world(tmp_path_factory: pytest.TempPathFactory) -> dict:
    tmp = tmp_path_factory.mktemp("renamed")
    merged = Graph()
    for module in MODULES:
        merged += Graph().parse(data_dir("ontologies") / f"{module}.ttl", format="turtle")
    renamed = _renamed_graph(merged)
    for prefix, module in (("rpaper", "paper"), ("rair", "airport"), ("rhos", "hospital"),
                           ("rrep", "replication")):
        renamed.bind(prefix, f"{NEW}{module}#")
    (tmp / "renamed.ttl").write_text(renamed.serialize(format="turtle"), encoding="utf-8")
    original = load_domain()
    copy = load_domain([tmp / "renamed.ttl"])
    # The mapping set: every condition and task of the original, exactly its renamed copy.
    terms = sorted(set(original.conditions) | set(original.tasks))
    terms = [t for t in terms if _rename(t) != t]
    rows = ["# curie_map:", f"#   old: {OLD}", f"#   new: {NEW}",
            "subject_id\tpredicate_id\tobject_id\tmapping_justification"]
    rows += [f"old:{t[len(OLD):]}\tskos:exactMatch\tnew:{t[len(OLD):]}\t"
             "semapv:ManualMappingCuration" for t in terms]
    (tmp / "renamed.sssom.tsv").write_text("\n".join(rows) + "\n", encoding="utf-8")
    for name in NAMES:
        folder = tmp / name
        folder.mkdir()
        for source in (PERSONAS / "personas" / name).glob("*.ttl"):
            (folder / source.name).write_text(_renamed_text(source), encoding="utf-8")
    for context in ("airport", "hospital"):
        (tmp / f"{context}.ttl").write_text(_renamed_text(PERSONAS / context / "context.ttl"),
                                            encoding="utf-8")
    mapping = load_mappings([tmp / "renamed.sssom.tsv"])
    return {"tmp": tmp, "original": original, "copy": copy, "mapping": mapping,
            "terms": len(terms)}


def _parties(world: dict, context: str, *, renamed: bool, mapped: bool | None) -> dict:
    """Each persona's party in ``context``; ``mapped`` None: no translator at all."""
    domain = world["copy" if renamed else "original"]
    folder = world["tmp"] if renamed else PERSONAS / "personas"
    ctx_file = world["tmp"] / f"{context}.ttl" if renamed else PERSONAS / context / "context.ttl"
    loaded_context = load_context(ctx_file, domain=domain)
    translator = None if mapped is None else Translator(
        domain, world["mapping"] if mapped else load_mappings([]))
    tasks = world["original"].default_tasks  # robot 1 (the bundled vocabulary) names them
    out = {}
    for name in NAMES:
        situation = Situation(domain, profile=load_profile(folder / name / "ethic_profiles.ttl",
                                                           domain=domain),
                              status=load_status(folder / name / f"user_status_{context}.ttl",
                                                 domain=domain),
                              context=loaded_context)
        graded = situation.graded_set() if translator is None else \
            translator.party_graded(situation, tasks)
        out[name] = Party(name=name, graded=graded, conditions=situation.conditions)
    return out


def _runs():
    return [(x, y, starter) for x, y in itertools.combinations(NAMES, 2) for starter in (1, 2)]


def _plain(entry) -> tuple:  # noqa: ANN001
    return (entry.turn, entry.kind, tuple(_rename(t) for t in entry.disclosed),
            entry.offer_size, entry.utility, entry.decision, entry.unknown)


@pytest.mark.parametrize("context", ["airport", "hospital"])
def test_an_exact_mapping_gives_the_shared_ontology_outcome(world: dict, context: str) -> None:
    assert world["terms"] > 30
    shared = _parties(world, context, renamed=False, mapped=None)
    first = _parties(world, context, renamed=False, mapped=True)
    second = _parties(world, context, renamed=True, mapped=True)
    runs = _runs()
    assert len(runs) == 90
    changed = []
    agreements = translated = 0
    for x, y, starter in runs:
        expected = negotiate(shared[x], shared[y], starter=starter)
        got = negotiate(first[x], second[y], starter=starter)
        if (got.winner, got.rounds) != (expected.winner, expected.rounds) or \
                [_plain(e) for e in got.transcript] != [_plain(e) for e in expected.transcript]:
            changed.append((x, y, starter))
        agreements += got.winner is not None
        translated += bool(got.translations)
        # Every term each robot received was read as its exact counterpart.
        for item in got.translations:
            assert item["via"] == "sssom:exactMatch", item
            if item["kind"] == "condition":
                assert _rename(item["understood_as"]) == _rename(item["offered"])
    assert changed == []
    assert translated == 90  # every run read the other's terms (the task, at least)
    assert agreements > 20  # not a vacuous equality of runs that never weigh anything


@pytest.mark.parametrize("context", ["airport", "hospital"])
def test_without_the_mapping_every_condition_is_not_understood(world: dict, context: str) -> None:
    first = _parties(world, context, renamed=False, mapped=False)
    second = _parties(world, context, renamed=True, mapped=False)
    for x, y, starter in _runs():
        result = negotiate(first[x], second[y], starter=starter)
        disclosed = {(1 if e.sender == y else 2, t) for e in result.transcript for t in e.disclosed}
        payload = result.as_json()
        reported = {(t["robot"], t["offered"]) for t in payload["translations"]
                    if t["kind"] == "condition"}
        assert reported == disclosed, (x, y, starter)
        assert all(t["understood_as"] is None and t["via"] == "not understood"
                   for t in payload["translations"])
        # Robot 2 cannot read the contended task either: it contends nothing for it.
        assert any(t["kind"] == "task" and t["robot"] == 2 for t in payload["translations"])
        for robot, term in disclosed:
            assert f"did not understand {x if robot == 2 else y}'s " in payload["explanation"]
            assert f"({term})" in payload["explanation"]
