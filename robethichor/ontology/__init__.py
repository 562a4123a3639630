"""Ontology and reasoning: loading, validation, rules, selection and situations.

See docs/architecture.md ("Ontology API"). Everything here works on rdflib
graphs at load time and hands the negotiation engine RDF-free values
(``StatusCondition``, ``GradedSet``).

Offline catalog (``owl:imports`` and JSON-LD contexts, never fetched):
``load_domain`` follows imports through it; ``bundled_catalog()`` maps the
bundled ontology IRIs (``https://w3id.org/robethichor/paper``, ``…/core``,
...) to their files, ``read_catalog(path)`` reads a Protégé
``catalog-v001.xml``, ``catalog_beside(file)`` gives the catalog a file's
imports resolve with, and ``resolve_imports(files, parse=...)`` lists what
they import.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from ._catalog import (
    CATALOG_FILE,
    Catalog,
    bundled_catalog,
    catalog_beside,
    read_catalog,
    resolve_imports,
)
from ._domain import Domain, check_domain, load_domain
from ._export import (
    legacy_active_profile,
    legacy_domain_files,
    legacy_export,
    legacy_profiles,
    legacy_user_status,
)
from ._kept_reports import keep_reports_on_disk, reports_kept_on_disk
from ._legacy import LegacyDocument, convert_legacy, read_json
from ._loading import (
    Assertion,
    Context,
    Document,
    Observations,
    Profile,
    Status,
    check_files,
    load_context,
    load_observations,
    load_profile,
    load_profiles,
    load_status,
    load_statuses,
    validate_graphs,
)
from ._mapping import MappingSet, load_mappings
from ._mapping_check import MappingProblem, check_mappings
from ._names import Names, names_of, party_label, task_origins
from ._namespaces import RE, bind_all, english_text
from ._report import ValidationReport, Violation
from ._rules import Inference, Rule, RuleOptions, domain_with_rules, load_rules
from ._selection import ActiveProfile, short_name
from ._situation import Situation
from ._translation import NOT_UNDERSTOOD, Translator
from ._validation import load_shapes, validate

if TYPE_CHECKING:  # loaded lazily by __getattr__ below; typed for the callers here
    from ._authoring import AuthoringReport, check_consistency, java_available


def __getattr__(name: str) -> object:
    # The OWL authoring check pulls in owlready2; import it only when asked for.
    if name in {"AuthoringReport", "check_consistency", "java_available"}:
        from . import _authoring

        return getattr(_authoring, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")

__all__ = [
    "CATALOG_FILE",
    "ActiveProfile",
    "Assertion",
    "AuthoringReport",
    "Catalog",
    "Context",
    "Document",
    "Domain",
    "check_domain",
    "Inference",
    "LegacyDocument",
    "MappingProblem",
    "MappingSet",
    "NOT_UNDERSTOOD",
    "Names",
    "Observations",
    "Profile",
    "RE",
    "Rule",
    "RuleOptions",
    "Situation",
    "Status",
    "Translator",
    "ValidationReport",
    "Violation",
    "bind_all",
    "bundled_catalog",
    "catalog_beside",
    "check_consistency",
    "check_files",
    "check_mappings",
    "convert_legacy",
    "english_text",
    "java_available",
    "keep_reports_on_disk",
    "domain_with_rules",
    "legacy_active_profile",
    "legacy_domain_files",
    "legacy_export",
    "legacy_profiles",
    "legacy_user_status",
    "load_context",
    "load_domain",
    "load_mappings",
    "load_observations",
    "load_profile",
    "load_profiles",
    "load_rules",
    "load_shapes",
    "load_status",
    "load_statuses",
    "names_of",
    "party_label",
    "read_catalog",
    "read_json",
    "reports_kept_on_disk",
    "resolve_imports",
    "short_name",
    "task_origins",
    "validate",
    "validate_graphs",
]
