"""robethichor: context-aware, ethics-based negotiation for autonomous robots.

Layout, after the RobEthiChor paper's architecture:

* ``robethichor.ontology`` — ontologies, SHACL validation, rules and SPARQL
  selection: from profile, status and observations to a ``GradedSet``;
* ``robethichor.negotiation`` — the alternating-offers protocol as a pure state
  machine, strategies, explanations, an in-memory transport;
* ``robethichor.transport`` — the Zenoh transport and the session layer that
  keeps both robots from taking the resource under faults;
* ``robethichor.agent`` — Ethical Context Manager, Ethics Manager,
  Negotiation Manager, Mission Controller and the REST connector;
* ``robethichor.experiments`` — the paper's EQ1/EQ2 and EQ3 evaluations;
* ``robethichor.cli`` — the ``robethichor`` command.
"""

from robethichor._errors import InputError, InvalidInputError, RobEthiChorError, RuntimeFailure
from robethichor._model import Contribution, GradedSet, StatusCondition

__all__ = [
    "Contribution",
    "GradedSet",
    "InputError",
    "InvalidInputError",
    "RobEthiChorError",
    "RuntimeFailure",
    "StatusCondition",
    "__version__",
]

__version__ = "0.1.0"
