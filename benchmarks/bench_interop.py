"""What reading another vocabulary costs a robot (docs/interop.md).

    python benchmarks/bench_interop.py [--sizes 25 100 300 1000] [--runs N]

For n own conditions and a mapping set of n rows (half ``skos:exactMatch``,
half ``skos:broadMatch`` into a two-level own hierarchy), it times, in
milliseconds (min and median over ``--runs``):

* ``setup``: a new ``Translator`` reading every term the mappings name (the
  SPARQL walk, once per robot and mapping set);
* ``graded``: adding those terms to one graded set (once per context change);
* ``negotiate own`` / ``negotiate foreign``: an n-condition negotiation in which
  every offered term is the receiver's own, or all of the other vocabulary
  and read through the mapping. A translated term costs the receiver the same
  dictionary look-up as an own one, so the two should match.
"""

from __future__ import annotations

import argparse
import statistics
import time

from rdflib import Graph, URIRef

from robethichor import GradedSet, StatusCondition
from robethichor.negotiation import Party, negotiate
from robethichor.ontology import Domain, MappingSet, Translator
from robethichor.ontology._mapping import Row
from robethichor.ontology._namespaces import OWL, RDF, RDFS, RE, SKOS

OWN = "https://example.org/bench/own#"
PEER = "https://example.org/bench/peer#"


def _world(n: int) -> tuple[Domain, MappingSet]:
    graph = Graph()
    for i in range(n):
        node = URIRef(f"{OWN}c{i}")
        graph.add((node, RDF.type, OWL.Class))
        parent = RE.StatusCondition if i < n // 10 + 1 else URIRef(f"{OWN}c{i % (n // 10 + 1)}")
        graph.add((node, RDFS.subClassOf, parent))
    mappings = MappingSet()
    for i in range(n):
        relation = SKOS.exactMatch if i % 2 == 0 else SKOS.broadMatch
        mappings.add(Row(f"{PEER}c{i}", str(relation), f"{OWN}c{i}", "bench", "bench", i + 1))
    return Domain(graph), mappings


def _times(fn, runs: int) -> tuple[float, float]:  # type: ignore[no-untyped-def]
    found = []
    for _ in range(runs):
        started = time.perf_counter()
        fn()
        found.append((time.perf_counter() - started) * 1e3)
    return min(found), statistics.median(found)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[25, 100, 300, 1000])
    parser.add_argument("--runs", type=int, default=5)
    args = parser.parse_args()
    print(f"{'n':>6} {'setup':>16} {'graded':>14} {'negotiate own':>16} "
          f"{'negotiate foreign':>18}   (ms: min / median)")
    for n in args.sizes:
        domain, mappings = _world(n)
        _ = domain.conditions, domain.broader  # the domain's own facts, derived at load
        setup = _times(lambda: Translator(domain, mappings)._conditions, args.runs)  # noqa: B023
        translator = Translator(domain, mappings)
        graded = GradedSet(weights={f"{OWN}c{i}": 1 for i in range(n)})
        fresh = [GradedSet(weights=dict(graded.weights)) for _ in range(args.runs)]
        adding = _times(lambda: translator.graded(fresh.pop()), args.runs)  # noqa: B023
        receiver = Party("receiver", translator.graded(graded),
                         [StatusCondition(f"{OWN}c{i}", i + 1) for i in range(n)])
        own = Party("own", graded, [StatusCondition(f"{OWN}c{i}", i + 1) for i in range(n)])
        foreign = Party("foreign", GradedSet(weights={f"{PEER}c{i}": 1 for i in range(n)}),
                        [StatusCondition(f"{PEER}c{i}", i + 1) for i in range(n)])
        plain = _times(lambda: negotiate(own, receiver, starter=1), args.runs)  # noqa: B023
        read = _times(lambda: negotiate(foreign, receiver, starter=1), args.runs)  # noqa: B023
        print(f"{n:>6} {setup[0]:>7.1f} / {setup[1]:>6.1f} {adding[0]:>6.2f} / {adding[1]:>5.2f} "
              f"{plain[0]:>7.2f} / {plain[1]:>6.2f} {read[0]:>8.2f} / {read[1]:>7.2f}")


if __name__ == "__main__":
    main()
