"""The offline catalog: ``owl:imports`` and JSON-LD contexts resolve to local files, never the web.

Real files: a Protégé-style domain with its ``catalog-v001.xml``
(``tests/data/catalog/protege``), a domain importing a file beside it by a
relative IRI, and an import that nothing resolves.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from robethichor._errors import InputError
from robethichor.cli import main
from robethichor.ontology import (
    Document,
    bundled_catalog,
    catalog_beside,
    load_domain,
    load_profile,
    read_catalog,
    resolve_imports,
)

ROOT = Path(__file__).resolve().parents[2]
DATA = ROOT / "tests" / "data" / "catalog"
ONTOLOGIES = ROOT / "ontologies"


def test_bundled_ontology_iris_and_version_iris_map_to_the_bundled_files():
    catalog = bundled_catalog()
    assert catalog.resolve("https://w3id.org/robethichor/paper") == (ONTOLOGIES / "paper.ttl")
    assert catalog.resolve("https://w3id.org/robethichor/core") == ONTOLOGIES / "core.ttl"
    assert catalog.resolve("https://w3id.org/robethichor/core/0.1.0") == ONTOLOGIES / "core.ttl"
    assert catalog.resolve("https://w3id.org/robethichor/paper#") == ONTOLOGIES / "paper.ttl"
    assert catalog.resolve("https://example.org/unknown") is None


def test_a_domain_importing_paper_loads_paper_and_core(tmp_path):
    mine = tmp_path / "mine.ttl"
    mine.write_text((DATA / "protege" / "mall.ttl").read_text().replace(
        ", <https://example.org/mall/places>", ""))
    domain = load_domain([mine], validate=False)
    # paper's dispositions and conditions came in through the import ...
    assert "https://w3id.org/robethichor/paper#injured" in domain.conditions
    assert str(ONTOLOGIES / "paper.ttl") in domain.sources
    # ... and the task of the author's own module is there.
    assert domain.tasks >= {"https://example.org/mall#useEscalator"}


def test_protege_catalog_with_group_and_xml_base_resolves_the_authors_module():
    catalog = read_catalog(DATA / "protege" / "catalog-v001.xml")
    target = DATA / "protege" / "places" / "mall-places.ttl"
    assert catalog.resolve("https://example.org/mall/places") == target
    assert catalog_beside(DATA / "protege" / "mall.ttl").resolve(
        "https://example.org/mall/places") == target
    domain = load_domain([DATA / "protege" / "mall.ttl"])
    assert "https://example.org/mall#Mall" in domain.context_classes
    assert str(target) in domain.sources


def test_validate_domain_importing_paper_just_works_on_the_command_line(capsys):
    code = main(["validate", "--no-reasoner", "--domain", str(DATA / "protege" / "mall.ttl")])
    out = capsys.readouterr()
    assert code == 0, out.out + out.err


def test_relative_imports_resolve_beside_the_importing_file_and_cycles_end():
    roots = [DATA / "relative" / "campus.ttl"]
    found = resolve_imports(roots)
    assert found == [(DATA / "relative" / "campus-places.ttl"), ONTOLOGIES / "core.ttl"]
    domain = load_domain(roots)
    assert "https://example.org/campus#Campus" in domain.context_classes


def test_an_unresolvable_import_is_an_error_naming_it(capsys):
    with pytest.raises(InputError) as caught:
        load_domain([DATA / "unresolvable.ttl"])
    assert "https://example.org/not-bundled-anywhere" in str(caught.value)
    assert str(DATA / "unresolvable.ttl") in str(caught.value)
    code = main(["validate", "--no-reasoner", "--domain", str(DATA / "unresolvable.ttl")])
    err = capsys.readouterr().err
    assert code == 2
    assert "not-bundled-anywhere" in err and "Traceback" not in err


def test_a_catalog_with_a_dtd_is_refused(tmp_path):
    catalog = tmp_path / "catalog-v001.xml"
    catalog.write_text('<?xml version="1.0"?>\n<!DOCTYPE catalog [<!ENTITY a "aaaa">]>\n'
                       '<catalog xmlns="urn:oasis:names:tc:entity:xmlns:xml:catalog"/>\n')
    with pytest.raises(InputError, match="refused"):
        read_catalog(catalog)


def test_json_ld_with_the_bundled_context_loads_and_a_remote_one_is_refused():
    domain = load_domain()
    profile = {
        "@context": "https://w3id.org/robethichor/context.jsonld",
        "@id": "https://example.org/p",
        "@type": "re:EthicalProfile",
    }
    loaded = load_profile(Document(json.dumps(profile), format="json-ld", source="upload"),
                          domain=domain)
    assert loaded.iri == "https://example.org/p"
    profile["@context"] = "http://127.0.0.1:9/context.jsonld"
    with pytest.raises(InputError, match="not in the offline catalog"):
        load_profile(Document(json.dumps(profile), format="json-ld", source="upload"),
                     domain=domain)


@pytest.mark.network
def test_an_import_of_a_local_url_is_never_fetched(tmp_path):
    """owl:imports of an http URL on a listening local port: an error, and no connection."""
    import socket

    listener = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    try:
        listener.bind(("127.0.0.1", 0))
        listener.listen(8)
        listener.settimeout(0.5)
        host, port = listener.getsockname()
        domain = tmp_path / "remote.ttl"
        domain.write_text(
            "@prefix owl: <http://www.w3.org/2002/07/owl#> .\n"
            f"<https://example.org/remote> a owl:Ontology ;\n"
            f"    owl:imports <http://{host}:{port}/x> .\n")
        with pytest.raises(InputError, match=f"{port}/x"):
            load_domain([domain])
        with pytest.raises(TimeoutError):
            listener.accept()  # nobody ever connected
    finally:
        listener.close()


def test_rdf_xml_as_protege_writes_it_loads_with_its_namespace_entities():
    """Protégé's RDF/XML declares namespace entities in a DOCTYPE; those plain ones expand."""
    domain = load_domain([DATA / "rdfxml" / "kiosk.owl"])
    assert "https://example.org/kiosk#Kiosk" in domain.context_classes
    assert "https://w3id.org/robethichor/paper#injured" in domain.conditions  # its import


def test_rdf_xml_with_a_nested_or_external_entity_is_still_refused(tmp_path):
    text = (DATA / "rdfxml" / "kiosk.owl").read_text()
    for entity in ('<!ENTITY twice "&re;&re;" >', '<!ENTITY file SYSTEM "file:///etc/passwd" >'):
        bad = tmp_path / "bad.owl"
        bad.write_text(text.replace('<!ENTITY owl "http://www.w3.org/2002/07/owl#" >', entity))
        with pytest.raises(InputError, match="DTD"):
            load_domain([bad])
