"""The paper's evaluation: EQ1/EQ2 scenarios (``replicate``) and EQ3 scalability.

Both experiments load their files through ``robethichor.ontology`` (the paper's
JSON is converted to RDF and takes the SHACL and SPARQL path) and run each
negotiation through a pluggable ``Runner`` (in memory by default; Zenoh agents
in ``robethichor.agent``). Results serialise with ``as_json()``; the plots
reproduce the paper's outcome overview and time figures.
"""

from ._layout import (
    DOMAIN_FILES,
    PersonaFiles,
    ScalabilityConfig,
    ScalabilityLayout,
    SimulationLayout,
    find_scalability,
    find_simulation,
)
from ._multilateral import (
    MultilateralResultSet,
    MultilateralRun,
    multilateral,
    plot_multilateral,
)
from ._plots import plot_outcomes, plot_scalability
from ._replicate import (
    Progress,
    ReplicationResult,
    ReplicationRun,
    default_replication_dir,
    replicate,
)
from ._runner import TRANSPORTS, MemoryRunner, Runner, RunOutcome, runner_for_transport
from ._scalability import ConfigSummary, ScalabilityResult, ScalabilityRun, scalability

__all__ = [
    "DOMAIN_FILES",
    "TRANSPORTS",
    "ConfigSummary",
    "MemoryRunner",
    "MultilateralResultSet",
    "MultilateralRun",
    "PersonaFiles",
    "Progress",
    "ReplicationResult",
    "ReplicationRun",
    "RunOutcome",
    "Runner",
    "ScalabilityConfig",
    "ScalabilityLayout",
    "ScalabilityResult",
    "ScalabilityRun",
    "SimulationLayout",
    "default_replication_dir",
    "find_scalability",
    "find_simulation",
    "multilateral",
    "plot_multilateral",
    "plot_outcomes",
    "plot_scalability",
    "replicate",
    "runner_for_transport",
    "scalability",
]
