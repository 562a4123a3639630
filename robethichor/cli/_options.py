"""The command line's option declarations, as ``Annotated`` aliases: one home for each.

A command declares a parameter as ``shapes: ShapesOption = []``, so an option
several commands take (``--shapes``, ``--rules``, ``--json``, the ROS
options of ``agent --ros-compat`` and ``ros-bridge``) reads the same in every
``--help`` and is changed in one place, and a command with many options
(``agent``, ``negotiate``) stays a short signature above its own work.
Options where two commands word the same flag differently (``agent --domain``
against ``negotiate --domain``) keep their own alias, named for the command.
Help left out here is filled in by ``_common.polish`` (``--domain``,
``--profile``, ...). Only typer is imported: every command module loads this.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

__all__ = [
    "DomainIdOption",
    "FilesOption",
    "FreeContextsOption",
    "JsonOption",
    "NamespaceOption",
    "RequireActiveOption",
    "RosDistroOption",
    "RouterOption",
    "RulesOption",
    "ShapesOption",
    "StrategyOption",
    "TransportOption",
]

# -- options every reasoning or validating command shares -------------------------------

#: ``--json``: the output as one JSON object, for scripts.
JsonOption = Annotated[bool, typer.Option("--json", help="One JSON object on stdout.")]
#: ``--domain``, ``--profile``, ... of ``validate``, ``explain`` and ``export legacy``.
FilesOption = Annotated[list[Path] | None, typer.Option(show_default=False)]
#: ``--rules DIR`` (repeatable), for every command that reasons.
RulesOption = Annotated[list[Path], typer.Option(
    "--rules", metavar="DIR",
    help="A folder of the domain's own rules (.rq files; repeat). They run with the bundled "
    "rules, which run only when the terms they conclude are loaded. A domain ontology can "
    "also declare its rules itself (re:rules <rules/>).")]
#: ``--shapes FILE`` (repeatable), on every command that validates.
ShapesOption = Annotated[list[Path], typer.Option(
    "--shapes", metavar="FILE",
    help="A SHACL shapes file (Turtle) added to the bundled shapes (repeat): every file is "
    "validated with both, e.g. a hospital's rule that every profile grades d1.")]
#: ``--free-contexts``: the paper's JSON may name contexts no ontology knows.
FreeContextsOption = Annotated[bool, typer.Option(
    "--free-contexts",
    help="Let a context name of the paper's JSON that no loaded ontology knows mint a new "
    "context class, as RobEthiChor-ROS does (default: an error listing the known names; "
    "a domain given as the paper's JSON pair always allows it).")]
#: ``--require-active-profile``: no active profile is an error, not a warning.
RequireActiveOption = Annotated[bool, typer.Option(
    "--require-active-profile",
    help="Exit 1 when a user has no active context profile (by default a warning: every "
    "condition then weighs 0).")]
#: ``--strategy`` of ``negotiate`` and the experiments.
StrategyOption = Annotated[str, typer.Option(
    "--strategy", metavar="NAME", help="declared | minimal | maximal | batch:K | deadline:R.")]
#: ``--transport`` of the experiments.
TransportOption = Annotated[str, typer.Option(
    "--transport", metavar="memory|zenoh",
    help="Run each negotiation in this process (memory) or between two agents over Zenoh.")]

# -- the options ``agent --ros-compat`` shares with ``ros-bridge`` ------------------------

RouterOption = Annotated[list[str] | None, typer.Option(
    "--router", help="Zenoh endpoint of the robot's router, e.g. tcp/192.0.2.7:7447 "
    "(repeatable)")]
NamespaceOption = Annotated[str, typer.Option(
    "--namespace", metavar="NAMESPACE",
    help="the robot's ROS namespace (the RobEthiChor launch file's ns)")]
DomainIdOption = Annotated[int | None, typer.Option(
    "--domain-id", min=0, max=232, help="ROS domain id (default: ROS_DOMAIN_ID, else 0)")]
RosDistroOption = Annotated[str, typer.Option(
    "--ros-distro", help="humble (type hash placeholder) or jazzy (RIHS01 type hashes)")]
