"""``export legacy``: everything an unmodified RobEthiChor-ROS robot needs, from the RDF.

What goes where:

* the active profile (``{"d1": 2, ...}``, what the ROS negotiation manager
  receives on ``active_profile``) to stdout, to ``-o FILE``, and to
  ``DIR/active_profile.json`` with ``--out DIR``; it needs ``--profile`` and
  ``--context``;
* with ``--out DIR``: the domain's ``disposition_activation.json`` and
  ``ethical_implications.json`` (the ROS negotiation manager's two
  parameters), ``ethic_profiles.json`` (with ``--profile``: the body of the
  ROS connector's ``POST /profile``) and ``user_status.json`` (with
  ``--status``: the body of its ``POST /status``, asserted and inferred
  conditions in disclosure order).

``--as-task t1`` exports the contended tasks under the one task name the
ROS mission controller asks for; whatever the ROS robot would get wrong
(a task it never asks for, a private condition it would disclose) is a
warning on stderr.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import typer

from robethichor._errors import InputError

__all__ = ["export_legacy"]


def _write(target: Path, payload: Any, written: list[Path] | None = None) -> None:
    try:
        target.write_text(json.dumps(payload, indent=4) + "\n", encoding="utf-8")
    except OSError as error:
        raise InputError(f"cannot write: {error}", source=target) from None
    if written is not None:
        written.append(target)


def _placeholders(name: str) -> tuple[Any, Any]:
    from rdflib import Graph

    from robethichor.ontology import Context, Profile

    return (Profile(graph=Graph(), iri=f"urn:robethichor:export:{name}:profile", user=None,
                    source="<no profile>"),
            Context(graph=Graph(), iri=f"urn:robethichor:export:{name}:context",
                    source="<no context>"))


def export_legacy(
    *, domain_files: list[Path] | None, profile: Path | None, status: Path | None,
    context: Path | None, observations: Path | None, out_file: Path | None,
    out_dir: Path | None, tasks: list[str] | None, as_task: str | None = None,
    rules: list[Path] | None = None,
) -> None:
    """Write what the options ask for (see the module docstring); warnings to stderr."""
    from robethichor.ontology import (
        Situation,
        legacy_active_profile,
        legacy_export,
        legacy_profiles,
        legacy_user_status,
        load_context,
        load_observations,
        load_profile,
        load_status,
    )

    from ._common import contended, domain_for

    if profile is None and status is None and out_dir is None:
        raise InputError(
            "say what to export: --profile/--context for the active profile, "
            "--out DIR for the domain's two files (and ethic_profiles.json, user_status.json "
            "with --profile, --status)",
            term="export legacy",
        )
    if status is not None and out_dir is None:
        raise InputError("user_status.json is written to --out DIR", term="--status")
    if out_file is not None and (profile is None or context is None):
        raise InputError("-o writes the active profile: it needs --profile and --context",
                         term="-o")
    if as_task is not None and not as_task.strip():
        raise InputError("--as-task needs a task name", term="--as-task")
    domain = domain_for(domain_files, rules)
    warnings: list[str] = []
    situation = None
    if profile is not None or status is not None:
        no_profile, no_context = _placeholders("cli")
        situation = Situation(
            domain,
            profile=no_profile if profile is None else load_profile(profile, domain=domain),
            status=None if status is None else load_status(status, domain=domain),
            context=no_context if context is None else load_context(context, domain=domain),
            observations=None if observations is None else load_observations(
                observations, domain=domain),
        )
    if profile is not None and context is not None:
        active = legacy_active_profile(situation)
        if out_file is not None:
            _write(out_file, active)
        elif out_dir is None:
            typer.echo(json.dumps(active, indent=2))
    elif profile is not None and out_dir is None:
        raise InputError("the active profile needs --context", term="--context")
    if out_dir is not None:
        task_iris, _ = contended(domain, tasks)
        exported = legacy_export(domain, tasks=task_iris, as_task=as_task)
        warnings.extend(exported.warnings)
        try:
            out_dir.mkdir(parents=True, exist_ok=True)
        except OSError as error:
            raise InputError(f"cannot write: {error}", source=out_dir) from None
        written: list[Path] = []
        _write(out_dir / "disposition_activation.json", exported.activations, written)
        _write(out_dir / "ethical_implications.json", exported.implications, written)
        if profile is not None:
            with_context = situation if context is not None else None
            _write(out_dir / "ethic_profiles.json",
                   legacy_profiles(situation.profile, domain, situation=with_context), written)
            if context is not None:
                _write(out_dir / "active_profile.json", legacy_active_profile(situation), written)
        if status is not None:
            user_status, status_warnings = legacy_user_status(situation)
            warnings.extend(status_warnings)
            _write(out_dir / "user_status.json", user_status, written)
        # Say what was written: a silent success reads as nothing having happened.
        typer.echo(f"wrote {len(written)} files to {out_dir}:")
        for path in written:
            typer.echo(f"  {path}")
    for warning in warnings:
        typer.echo(f"warning: {warning}", err=True)
