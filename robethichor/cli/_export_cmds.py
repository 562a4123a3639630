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
from typing import TYPE_CHECKING, Annotated

import typer

from robethichor._errors import InputError

from ._options import FilesOption, RulesOption

if TYPE_CHECKING:
    from robethichor.ontology import Domain, Situation

__all__ = ["export_legacy", "export_legacy_command"]


def export_legacy_command(
    domain: FilesOption = None,
    profile: Annotated[Path | None, typer.Option(help="Profile to export.")] = None,
    status: Annotated[Path | None, typer.Option(help="User status.")] = None,
    context: Annotated[Path | None, typer.Option(help="Context.")] = None,
    observations: Annotated[Path | None, typer.Option(help="Observations.")] = None,
    output: Annotated[
        Path | None, typer.Option("-o", "--output", help="Active profile JSON file.")
    ] = None,
    out: Annotated[
        Path | None, typer.Option("--out", help="Folder for the domain's two JSON files.")
    ] = None,
    tasks: Annotated[
        list[str] | None, typer.Option("--tasks", "--task", help="Tasks to export.")
    ] = None,
    as_task: Annotated[str | None, typer.Option(
        "--as-task", help="Export the contended tasks under this one name: t1 for an "
        "unmodified RobEthiChor-ROS robot, whose mission controller asks only for t1.")
    ] = None,
    rules: RulesOption = [],  # noqa: B006
    force: Annotated[bool, typer.Option(
        "--force", help="Overwrite existing output files (an input file never).")] = False,
) -> None:
    """The RobEthiChor-ROS JSON: active profile, domain files, profile and status uploads.

    With --out DIR: disposition_activation.json, ethical_implications.json,
    and with --profile ethic_profiles.json (the ROS connector's POST /profile
    body), with --status user_status.json (its POST /status body). An
    existing file is kept unless --force; an input is never written over.
    """
    export_legacy(domain_files=domain, profile=profile, status=status, context=context,
                  observations=observations, out_file=output, out_dir=out, tasks=tasks,
                  as_task=as_task, rules=rules, force=force)


def export_legacy(
    *, domain_files: list[Path] | None, profile: Path | None, status: Path | None,
    context: Path | None, observations: Path | None, out_file: Path | None,
    out_dir: Path | None, tasks: list[str] | None, as_task: str | None = None,
    rules: list[Path] | None = None, force: bool = False,
) -> None:
    """Write what the options ask for (see the module docstring); warnings to stderr."""
    from robethichor.ontology import legacy_active_profile

    from ._common import check_targets, domain_for

    _check_options(profile, status, context, out_file, out_dir, as_task)
    inputs = [p for p in (*(domain_files or ()), profile, status, context, observations, *(
        rules or ())) if p is not None]
    check_targets(_targets(out_file, out_dir, profile=profile is not None,
                           status=status is not None, context=context is not None),
                  inputs, force=force)
    domain = domain_for(domain_files, rules)
    situation = None
    if profile is not None or status is not None:
        situation = _situation(domain, profile, status, context, observations)
    if situation is not None and profile is not None and context is not None:
        active = legacy_active_profile(situation)
        if out_file is not None:
            _write(out_file, active)
        elif out_dir is None:
            typer.echo(json.dumps(active, indent=2))
    elif profile is not None and out_dir is None:
        raise InputError("the active profile needs --context", term="--context")
    warnings: list[str] = []
    if out_dir is not None:
        warnings = _write_folder(out_dir, domain, situation, tasks=tasks, as_task=as_task,
                                 with_profile=profile is not None,
                                 with_status=status is not None,
                                 with_context=context is not None)
    for warning in warnings:
        typer.echo(f"warning: {warning}", err=True)


def _targets(out_file: Path | None, out_dir: Path | None, *, profile: bool, status: bool,
             context: bool) -> list[Path]:
    """Every file the options will write (``_write_folder`` writes the same ones)."""
    targets = [out_file] if out_file is not None and profile and context else []
    if out_dir is not None:
        written = {"disposition_activation.json": True, "ethical_implications.json": True,
                   "ethic_profiles.json": profile, "active_profile.json": profile and context,
                   "user_status.json": status}
        targets += [out_dir / name for name, wanted in written.items() if wanted]
    return targets


def _check_options(profile: Path | None, status: Path | None, context: Path | None,
                   out_file: Path | None, out_dir: Path | None, as_task: str | None) -> None:
    """Refuse a combination of options that says nothing to export, or where to."""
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


def _situation(domain: Domain, profile: Path | None, status: Path | None,
               context: Path | None, observations: Path | None) -> Situation:
    """The user's situation; a missing profile or context is an empty placeholder.

    ``--status`` alone exports the status, which needs no profile, and the
    profiles alone need no context: the placeholders stand in for them.
    """
    from rdflib import Graph

    from robethichor.ontology import (
        Context,
        Profile,
        Situation,
        load_context,
        load_observations,
        load_profile,
        load_status,
    )

    return Situation(
        domain,
        profile=Profile(graph=Graph(), iri="urn:robethichor:export:cli:profile", user=None,
                        source="<no profile>") if profile is None
        else load_profile(profile, domain=domain),
        status=None if status is None else load_status(status, domain=domain),
        context=Context(graph=Graph(), iri="urn:robethichor:export:cli:context",
                        source="<no context>") if context is None
        else load_context(context, domain=domain),
        observations=None if observations is None else load_observations(
            observations, domain=domain),
    )


def _write_folder(out_dir: Path, domain: Domain, situation: Situation | None, *,
                  tasks: list[str] | None, as_task: str | None, with_profile: bool,
                  with_status: bool, with_context: bool) -> list[str]:
    """``--out DIR``: the domain's two files and the uploads; says what it wrote; warnings."""
    from robethichor.ontology import (
        legacy_active_profile,
        legacy_export,
        legacy_profiles,
        legacy_user_status,
    )

    from ._common import contended

    task_iris, _ = contended(domain, tasks)
    exported = legacy_export(domain, tasks=task_iris, as_task=as_task)
    warnings = list(exported.warnings)
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise InputError(f"cannot write: {error}", source=out_dir) from None
    written: list[Path] = []
    _write(out_dir / "disposition_activation.json", exported.activations, written)
    _write(out_dir / "ethical_implications.json", exported.implications, written)
    if situation is not None and with_profile:
        _write(out_dir / "ethic_profiles.json",
               legacy_profiles(situation.profile, domain,
                               situation=situation if with_context else None), written)
        if with_context:
            _write(out_dir / "active_profile.json", legacy_active_profile(situation), written)
    if situation is not None and with_status:  # a situation always has a status, maybe empty
        user_status, status_warnings = legacy_user_status(situation)
        warnings.extend(status_warnings)
        _write(out_dir / "user_status.json", user_status, written)
    # Say what was written: a silent success reads as nothing having happened.
    typer.echo(f"wrote {len(written)} files to {out_dir}:")
    for path in written:
        typer.echo(f"  {path}")
    return warnings


def _write(target: Path, payload: object, written: list[Path] | None = None) -> None:
    try:
        target.write_text(json.dumps(payload, indent=4) + "\n", encoding="utf-8")
    except OSError as error:
        raise InputError(f"cannot write: {error}", source=target) from None
    if written is not None:
        written.append(target)
