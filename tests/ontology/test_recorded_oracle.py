"""The recorded plain-pyshacl oracle (``tests/oracle_support.py``) is never stale.

``test_native_verdicts`` and ``test_shapes_truth`` compare robethichor's
verdicts with plain pyshacl's as recorded. These tests hold the record to
what it promises, on a two-line shape: a current record is used without a
pyshacl run; a changed shape, document or pyshacl/rdflib version is a new
key and is validated live, never answered from the record; a false record
fails the sample check (naming the seed) and the ``live`` mode; the sample
rotates through every document; a blank-node focus is never recorded; a
graph's digest tells its blank-node structure but not its labels; and a
record does not depend on the folder of the clone.
"""

from __future__ import annotations

import json

import oracle_support
import pytest
from oracle_support import MODE_VAR, SEED_VAR, Oracle, graph_digest
from rdflib import Graph

PREFIXES = ("@prefix sh: <http://www.w3.org/ns/shacl#> .\n"
            "@prefix ex: <http://example.org/o#> .\n")
SHAPE = PREFIXES + ("ex:S a sh:NodeShape ; sh:targetClass ex:C ;\n"
                    "  sh:property [ sh:path ex:p ; sh:minCount {count} ] .\n")
MIN_COUNT = ("http://example.org/o#a", "MinCountConstraintComponent", "Violation")


def _graph(text: str) -> Graph:
    return Graph().parse(data=PREFIXES + text, format="turtle")


def _shapes(count: int = 1) -> Graph:
    return Graph().parse(data=SHAPE.format(count=count), format="turtle")


DATA = "ex:a a ex:C ."
EMPTY = Graph()


def _recorded(tmp_path, monkeypatch, results: list | None = None) -> Oracle:
    """A record of ``doc`` written by a refresh run, its results replaced by ``results``."""
    monkeypatch.setenv(MODE_VAR, "refresh")
    writer = Oracle("unit", ["doc"], folder=tmp_path)
    assert writer.verdict("doc", _graph(DATA), EMPTY, _shapes()) == {MIN_COUNT}
    writer.close()
    if results is not None:
        path = tmp_path / "unit.json"
        text = json.loads(path.read_text())
        text["entries"]["doc"]["results"] = results
        path.write_text(json.dumps(text))
    monkeypatch.delenv(MODE_VAR)
    return Oracle("unit", ["doc"], folder=tmp_path)


def test_a_current_record_is_used_without_running_pyshacl(tmp_path, monkeypatch):
    oracle = _recorded(tmp_path, monkeypatch)

    def refuse(*_args: object, **_kwargs: object) -> None:
        raise AssertionError("pyshacl ran for a recorded document")

    monkeypatch.setattr(oracle_support.pyshacl, "validate", refuse)
    assert oracle.verdict("doc", _graph(DATA), EMPTY, _shapes()) == {MIN_COUNT}
    assert oracle.live == [] and oracle.stale == []


def test_a_changed_shape_or_document_is_validated_live_never_from_the_record(
    tmp_path, monkeypatch
):
    # a false record (no result) under the current key: used while the key holds ...
    oracle = _recorded(tmp_path, monkeypatch, results=[])
    assert oracle.verdict("doc", _graph(DATA), EMPTY, _shapes()) == set()
    # ... and never once the shape (a deliberately changed key) or the document changes
    assert oracle.verdict("doc", _graph(DATA), EMPTY, _shapes(count=2)) == {MIN_COUNT}
    assert oracle.verdict("doc", _graph(DATA + " ex:b a ex:C ."), EMPTY, _shapes()) == {
        MIN_COUNT, ("http://example.org/o#b", *MIN_COUNT[1:])}
    assert oracle.verdict("doc", _graph(DATA), _graph("ex:c a ex:D ."), _shapes()) == {
        MIN_COUNT}
    assert oracle.stale == ["doc"] * 3 and len(oracle.live) == 3
    with pytest.warns(UserWarning, match=f"{MODE_VAR}=refresh"):
        oracle.close()


def test_an_upgraded_pyshacl_or_rdflib_is_a_new_key(tmp_path, monkeypatch):
    oracle = _recorded(tmp_path, monkeypatch, results=[])
    for module in (oracle_support.pyshacl, oracle_support.rdflib):
        with monkeypatch.context() as patch:
            patch.setattr(module, "__version__", "99.0")
            assert oracle.verdict("doc", _graph(DATA), EMPTY, _shapes()) == {MIN_COUNT}
    assert oracle.stale == ["doc", "doc"]


def test_a_false_record_fails_the_sample_check_naming_the_seed(tmp_path, monkeypatch):
    oracle = _recorded(tmp_path, monkeypatch, results=[])
    monkeypatch.setenv(SEED_VAR, "7")
    assert oracle.sample() == ["doc"]
    with pytest.raises(AssertionError, match=f"{SEED_VAR}=7") as failed:
        oracle.check_sample(iter([("doc", _graph(DATA), EMPTY, _shapes())]))
    assert "MinCountConstraintComponent" in str(failed.value)
    # a true record passes it
    good = _recorded(tmp_path, monkeypatch)
    assert good.check_sample(iter([("doc", _graph(DATA), EMPTY, _shapes())])) == 1


def test_the_live_mode_checks_every_current_record(tmp_path, monkeypatch):
    _recorded(tmp_path, monkeypatch, results=[])
    monkeypatch.setenv(MODE_VAR, "live")
    oracle = Oracle("unit", ["doc"], folder=tmp_path)
    with pytest.raises(AssertionError, match="not a live run's"):
        oracle.verdict("doc", _graph(DATA), EMPTY, _shapes())


def test_the_sample_rotates_through_every_document(monkeypatch):
    names = [f"d{i}" for i in range(7)]
    oracle = Oracle("unit-rotation", [*names, "unrecorded"], sample_size=2)
    assert oracle.sample(0) == []  # drawn from recorded documents only
    oracle.recorded = {name: {"key": "k", "results": []} for name in names}
    samples = [oracle.sample(seed) for seed in range(4)]
    assert all(len(s) <= 2 for s in samples) and sorted(sum(samples, [])) == names
    assert oracle.sample(4) == samples[0]  # a seed repeats its sample
    monkeypatch.setenv(SEED_VAR, "2")
    assert oracle.sample() == samples[2]


def test_a_blank_node_focus_is_never_recorded(tmp_path, monkeypatch):
    monkeypatch.setenv(MODE_VAR, "refresh")
    oracle = Oracle("unit", ["doc"], folder=tmp_path)
    found = oracle.verdict("doc", _graph("[] a ex:C ."), EMPTY, _shapes())
    assert len(found) == 1 and oracle.fresh == {}


def test_a_record_does_not_depend_on_the_clones_folder(tmp_path, monkeypatch):
    here = oracle_support.ROOT.as_uri()
    elsewhere = (("file:///elsewhere/clone", "urn:checkout"), ("/elsewhere/clone", "@checkout@"))

    def document(root: str) -> Graph:
        return _graph(f"<{root}/x.json#a> a ex:C .")

    monkeypatch.setenv(MODE_VAR, "refresh")
    oracle = Oracle("unit", ["doc"], folder=tmp_path)
    oracle.verdict("doc", document(here), EMPTY, _shapes())
    oracle.close()
    assert "urn:checkout/x.json#a" in (tmp_path / "unit.json").read_text()
    monkeypatch.delenv(MODE_VAR)
    monkeypatch.setattr(oracle_support, "_CHECKOUT", elsewhere)
    moved = Oracle("unit", ["doc"], folder=tmp_path)
    found = moved.verdict("doc", document("file:///elsewhere/clone"), EMPTY, _shapes())
    assert found == {("file:///elsewhere/clone/x.json#a", *MIN_COUNT[1:])}
    assert moved.live == []


def test_the_digest_tells_blank_node_structure_not_labels():
    one = _graph("ex:a ex:p [ ex:q 1 ] , [ ex:q 2 ] .")
    again = _graph("ex:a ex:p [ ex:q 2 ] , [ ex:q 1 ] .")  # new labels, same graph
    other = _graph("ex:a ex:p [ ex:q 1 , 2 ] , [ ex:q 2 ] .")
    assert graph_digest(one) == graph_digest(again) != graph_digest(other)
    assert graph_digest(_graph(DATA)) != graph_digest(_graph(DATA + " ex:a ex:p 1 ."))
    assert graph_digest(_graph('ex:a ex:p "1" .')) != graph_digest(_graph("ex:a ex:p 1 ."))
