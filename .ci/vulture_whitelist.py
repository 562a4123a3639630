"""Names vulture cannot see used, each with who uses it (pyproject's [tool.vulture]).

Vulture only parses this file: names a framework or a caller outside the code
reads. Dead code is removed, never listed here (the dead code found on
2026-12-22 was removed the same day).
"""

from vulture.whitelist_utils import Whitelist

_ = Whitelist()

# -- used by a framework --------------------------------------------------------------
# pydantic response and request models: the fields are the JSON the connector sends.
_.unchanged_observations  # agent/_schemas.py
_.uptime  # agent/_schemas.py
_.deleted  # agent/_schemas.py
_.svg  # app/_routes.py PairingAnswer
_.expires_in  # app/_routes.py PairingAnswer
# dataclass fields: parsed values kept whole, read by callers and tests' reprs.
_.passenger  # app/_bcbp.py BoardingPass
_.booking  # app/_bcbp.py BoardingPass
_.compartment  # app/_bcbp.py BoardingPass
_.rushing_margin  # ontology/_rules.py RuleOptions (passed to the rules by field)
_.boarding_margin  # ontology/_rules.py
_.elderly_age  # ontology/_rules.py
_.fever_celsius  # ontology/_rules.py
# Attributes set on third-party objects, which read them.
_.width  # cli/_common.py: rich Console
_.display_type_rich  # cli/_common.py: typer's parameter
_.get_metavar  # cli/_common.py: the click type's, called by typer <= 0.28's help
_.make_metavar  # cli/_common.py: typer <= 0.28's argument, called for its usage line
# Arguments that exist for the cache key (functools.lru_cache).
_.mtime_ns  # ontology/_parse.py _parsed
# A uvicorn.Server method overridden (uvicorn calls it while serving).
_.capture_signals  # agent/_process.py Server
# A rich.Console method overridden (rich calls it when stdout's reader went away).
_.on_broken_pipe  # cli/_common.py console()
# Module __getattr__ (PEP 562): lazy names of robethichor.ontology and .transport.
_.__getattr__
# An enum member of the ROS graph's kinds, named for completeness of the table.
_.CLIENT  # ros/_graph.py
# A term of the closed core namespace (rdflib DefinedNamespace), declared, not read.
_.PublicSpace  # ontology/_namespaces.py RE
# Public API documented in docs/architecture.md.
_.with_status  # ontology/_situation.py Situation

