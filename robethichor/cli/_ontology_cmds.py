"""``validate``, ``explain``, ``import``, ``export legacy``: the ontology layer on the command line.

The heavy modules (rdflib, pyshacl, owlready2) are imported inside the
commands, so ``robethichor --help`` stays quick. Every user mistake is a
``RobEthiChorError`` that the shell in ``robethichor.cli`` turns into its
message and exit code: 1 when a file does not conform, 2 when it cannot be
read (with file and line) or a term on the command line is unknown.

``validate --domain F`` also runs the OWL authoring check (HermiT through
owlready2, needs Java) on the given domain; ``--no-reasoner`` skips it.
Without ``--domain`` the bundled ontologies are checked with SHACL only (they
are checked with HermiT by their own tests).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any

import typer

from robethichor._errors import EXIT_INVALID, InputError, InvalidInputError

from ._options import (
    FilesOption,
    FreeContextsOption,
    JsonOption,
    RequireActiveOption,
    RulesOption,
    ShapesOption,
)
from ._validation_cmds import (
    _console,
    configured,
    no_contended_task,
    print_warnings,
    run_validate,
    warning_lines,
)

if TYPE_CHECKING:
    from rdflib import Graph

    from robethichor.ontology import Situation

__all__ = ["register"]


def _echo_json(payload: dict[str, Any]) -> None:
    typer.echo(json.dumps(payload, indent=2, ensure_ascii=False))


# -- explain --------------------------------------------------------------------


def _situation(
    domain_files: list[Path] | None,
    profile: Path,
    status: Path | None,
    context: Path,
    observations: Path | None,
    rules: list[Path] | None = None,
    shapes: list[Path] | None = None,
    free_contexts: bool = False,
) -> Situation:
    from robethichor.ontology import (
        Situation,
        load_context,
        load_observations,
        load_profile,
        load_status,
        reports_kept_on_disk,
    )

    from ._common import domain_for

    with reports_kept_on_disk():  # the same bytes again: pyshacl's kept verdict (issue 20)
        domain = configured(domain_for(domain_files, rules), shapes, free_contexts)
        return Situation(
            domain,
            profile=load_profile(profile, domain=domain),
            status=None if status is None else load_status(status, domain=domain),
            context=load_context(context, domain=domain),
            observations=None if observations is None else load_observations(
                observations, domain=domain
            ),
        )


def _explanation(situation: Situation, tasks: list[str] | None) -> dict[str, Any]:  # JSON
    from robethichor.ontology import names_of, party_label

    from ._common import contended

    task_iris, task_listing = contended(situation.domain, tasks)
    graded = situation.graded_set(task_iris)
    inferred_classes = {
        i.object: i.rule for i in situation.inferences if i.predicate.endswith("#type")
    }
    own = {c.term for c in situation.conditions}
    active = situation.active_profile
    # A document's own nodes as that document writes them (its ``:``).
    names = names_of(situation.domain)
    in_context = names.extended(situation.context.graph.namespaces()).short
    in_profile = names.extended(situation.profile.graph.namespaces()).short
    return {
        "context": {
            "iri": situation.context.iri,
            "iri_short": in_context(situation.context.iri),
            "classes": [
                {"class": c, "inferred_by": inferred_classes.get(c)}
                for c in situation.context_classes
            ],
            "attributes": {p: list(v) for p, v in situation.context_attributes.items()},
        },
        "user": situation.user,
        "user_label": party_label(situation.user, [situation.status.graph,
                                                   situation.profile.graph]),
        "conditions": [
            {
                "condition": c.term,
                "label": graded.label(c.term),
                "order": c.order,
                "inferred_by": c.inferred_by,
                "disclosable": c.disclosable,
                "weight": graded.weight(c.term),
            }
            for c in situation.conditions
        ],
        "inferences": [
            {"subject": i.subject, "predicate": i.predicate, "object": i.object, "rule": i.rule}
            for i in situation.inferences
        ],
        "observed_facts": [
            {"subject": f.subject, "predicate": f.predicate, "value": f.value,
             "used_by": list(f.used_by)}
            for f in situation.observed_facts
        ],
        "active_profile": None if active is None else {
            "context_profile": active.context_profile,
            "context_profile_short": in_profile(active.context_profile),
            "context_class": active.context_class,
        },
        "active_profile_reason": situation.active_profile_reason,
        "tasks": sorted(graded.tasks),
        "contended_tasks": task_listing,
        "prefixes": dict(names.prefixes),
        "graded_set": [
            {
                "condition": term,
                "label": graded.label(term),
                "weight": weight,
                "yours": term in own,
                "contributions": [
                    {"task": k.task, "disposition": k.disposition, "grade": k.grade,
                     "sign": k.sign}
                    for k in graded.contributions.get(term, ())
                ],
            }
            for term, weight in sorted(
                graded.weights.items(),
                key=lambda kv: (kv[0] not in own, graded.label(kv[0]).lower()),
            )
        ],
    }


def _print_explanation(data: dict[str, Any]) -> None:
    from rich.table import Table

    from robethichor.ontology import Names

    from ._common import task_lines

    names = Names(data["prefixes"].items())
    _short = names.short  # the prefixes of the loaded files, the author's included
    console = _console()
    ctx = data["context"]
    console.print(f"[bold]Context[/bold] {ctx.get('iri_short') or _short(ctx['iri'])}")
    for c in ctx["classes"]:
        how = f"inferred by {_short(c['inferred_by'])}" if c["inferred_by"] else "asserted"
        console.print(f"  class {_short(c['class'])} ({how})", markup=False)
    for prop, values in ctx["attributes"].items():
        console.print(f"  {_short(prop)} = {', '.join(values)}", markup=False)
    if data["observed_facts"]:
        console.print("[bold]Observed[/bold]")
    # The context and the user by role: their IRIs are in the lines above, and
    # the facts read as what was observed of them.
    roles = {data["context"]["iri"]: "context", data.get("user"): "user"}
    for fact in data["observed_facts"]:
        used = ", ".join(_short(r) for r in fact["used_by"])
        who = roles.get(fact["subject"]) or _short(fact["subject"])
        console.print(f"  {who}: {_short(fact['predicate'])} = "
                      f"{fact['value']} ({'used by ' + used if used else 'no rule used it'})",
                      markup=False, highlight=False)
    table = Table(title=f"Conditions of {data.get('user_label') or _short(data['user'])}")
    for column in ("#", "condition", "source", "disclosure", "weight"):
        table.add_column(column)
    for c in data["conditions"]:
        source = f"inferred by {_short(c['inferred_by'])}" if c["inferred_by"] else "asserted"
        table.add_row(str(c["order"]), c["label"], source,
                      "disclosable" if c["disclosable"] else "private", str(c["weight"]))
    console.print(table)
    active = data["active_profile"]
    if active is None:
        console.print("[bold]Active profile[/bold]: [bold red]none[/bold red] — every "
                      "condition weighs 0", highlight=False)
    else:
        console.print(
            f"[bold]Active profile[/bold]: "
            f"{active.get('context_profile_short') or _short(active['context_profile'])} "
            f"for {_short(active['context_class'])}", highlight=False
        )
    console.print(f"  why: {names.text(data['active_profile_reason'])}", markup=False)
    for line in task_lines(data["contended_tasks"], names):
        console.print(line, markup=False, highlight=False)
    graded = Table(title="Graded set (tasks: " + ", ".join(_short(t) for t in data["tasks"]) + ")")
    for column in ("condition", "weight", "activations (disposition: sign x grade)", "yours"):
        graded.add_column(column, overflow="fold")
    for row in data["graded_set"]:
        parts = [
            f"{_short(k['disposition'])}: {'+' if k['sign'] > 0 else '-'}"
            f"{'N/A' if k['grade'] is None else k['grade']}"
            for k in row["contributions"]
        ]
        graded.add_row(row["label"], str(row["weight"]), ", ".join(parts) or "-",
                       "yes" if row["yours"] else "")
    console.print(graded)


# -- import ---------------------------------------------------------------------


def _import_targets(files: list[Path], out_dir: Path | None, out_file: Path | None,
                    force: bool) -> list[Path]:
    """Where each converted file goes, checked before anything is written.

    ``--out DIR`` writes ``<stem>.ttl`` per input; inputs with the same stem
    (``A/ethic_profiles.json``, ``B/ethic_profiles.json``) get their folder's
    name in front (``A-ethic_profiles.ttl``), and inputs that still collide
    are an error. An existing file is never overwritten without ``--force``,
    and an input never at all.
    """
    if out_file is not None:
        targets = [out_file] * len(files)
    elif out_dir is not None:
        if out_dir.exists() and not out_dir.is_dir():
            raise InputError("--out must name a folder (use -o FILE for one Turtle file)",
                             source=out_dir)
        stems = [p.stem for p in files]
        names = [f"{p.parent.name}-{p.stem}" if stems.count(p.stem) > 1 else p.stem
                 for p in files]
        clashes = sorted({n for n in names if names.count(n) > 1})
        if clashes:
            same = [str(p) for p, n in zip(files, names, strict=True) if n in clashes]
            raise InputError(f"these inputs would be written to the same file(s) "
                             f"{', '.join(c + '.ttl' for c in clashes)}: {', '.join(same)}; "
                             "convert them into different folders", term="--out")
        targets = [out_dir / f"{n}.ttl" for n in names]
    else:
        return []
    from ._common import check_targets

    check_targets(targets, files, force=force)
    return targets


def _import(files: list[Path], out_dir: Path | None, out_file: Path | None,
            domain_files: list[Path] | None, base: str | None, *, force: bool = False,
            shapes: list[Path] | None = None, free_contexts: bool = False) -> None:
    from rdflib import Graph

    from robethichor.ontology import (
        bind_all,
        convert_legacy,
        load_domain,
        read_json,
        validate,
        validate_graphs,
    )

    if out_dir is not None and out_file is not None:
        raise InputError("give either --out DIR or -o FILE, not both", term="--out")
    if out_dir is None and out_file is None and len(files) > 1:
        raise InputError("several files need --out DIR (or -o FILE to merge them)", term="--out")
    targets = _import_targets(files, out_dir, out_file, force)
    domain = configured(load_domain(domain_files or None), shapes, free_contexts)
    outputs: list[tuple[Path, Graph]] = []
    warnings: list[str] = []
    for path in files:
        if path.suffix.lower() != ".json":
            raise InputError("import reads RobEthiChor-ROS .json files", source=path)
        data = read_json(path)
        file_base = None if base is None else f"{base.rstrip('#/')}/{path.stem}#"
        converted = convert_legacy(data, path, domain=domain, base=file_base)
        graph = converted.graph
        if converted.kind in ("activations", "implications"):
            warnings += [f"{path}: {n.message}" for n in converted.notes]
            report = validate(graph) if converted.kind == "activations" else None
            if report is not None and not report.conforms:
                text = report.text(source=str(path))
                raise InvalidInputError(f"{path}: does not conform:\n{text}", report=report)
            outputs.append((path, graph))
            continue
        report = validate_graphs([(graph, str(path))], domain=domain)
        warnings += [f"{path}: {v.message}" for v in report.warnings]
        outputs.append((path, graph))
    print_warnings(warnings)
    if out_file is not None:
        merged = bind_all(Graph())
        for _, graph in outputs:
            merged += graph
        _write(out_file, merged)
        # Say what was written, as export legacy does: a silent success reads as nothing.
        typer.echo(f"wrote {out_file} ({len(outputs)} input file{'s' * (len(outputs) > 1)})")
    elif out_dir is not None:
        try:
            out_dir.mkdir(parents=True, exist_ok=True)
        except OSError as error:
            raise InputError(f"cannot create the folder: {error.strerror}", source=out_dir) \
                from None
        for (_, graph), target in zip(outputs, targets, strict=True):
            _write(target, graph)
        typer.echo(f"wrote {len(targets)} file{'s' * (len(targets) > 1)} to {out_dir}:")
        for target in targets:
            typer.echo(f"  {target}")
    else:
        typer.echo(outputs[0][1].serialize(format="turtle"))


def _write(target: Path, graph: Graph) -> None:
    """Write ``graph`` as Turtle to ``target`` through a temporary file (never half a file)."""
    import os
    import tempfile

    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", dir=target.parent or Path("."))
        with os.fdopen(fd, "w", encoding="utf-8") as out:
            out.write(graph.serialize(format="turtle"))
        os.replace(tmp, target)
    except OSError as error:
        raise InputError(f"cannot write: {error.strerror or error}", source=target) from None


# -- registration ---------------------------------------------------------------


def validate_command(
    domain: FilesOption = None,
    profile: FilesOption = None,
    status: FilesOption = None,
    context: FilesOption = None,
    observations: FilesOption = None,
    as_json: JsonOption = False,
    reasoner: Annotated[
        bool | None, typer.Option(
            "--reasoner/--no-reasoner",
            help="With --domain, also run the OWL reasoner (HermiT, needs Java). Default: "
            "run it when Java is there, else skip it with a warning; --reasoner fails "
            "without Java (exit 3).", show_default=False)
    ] = None,
    shapes: ShapesOption = [],  # noqa: B006
    strict: Annotated[bool, typer.Option(
        "--strict", help="Exit 1 on warnings too (what RobEthiChor-ROS tolerates).")] = False,
    free_contexts: FreeContextsOption = False,
    mapping: Annotated[list[Path] | None, typer.Option(
        "--mapping", metavar="FILE",
        help="Check a mapping set (SSSOM TSV or Turtle; repeat) against the --domain "
        "files (default: the bundled ontologies): missing classes, unknown terms, "
        "cycles, conflicting exact matches (docs/interop.md).")] = None,
) -> None:
    """Check ontologies, profiles, statuses, contexts, observations (SHACL; OWL: --domain).

    With no option at all, checks the bundled ontologies and the bundled
    examples (the ten replication personas and their contexts). Lists
    every violation, then the warnings apart, then which files conform
    and which do not.

    Exit 0 when everything conforms, 1 with a report (file, term,
    constraint, message) when not (or on a warning with --strict), 2 when
    a file cannot be read, 3 when --reasoner is given and Java is missing.
    With --mapping, only the mapping sets are checked, against --domain.
    """
    if mapping:
        from ._interop import check_mapping_files

        check_mapping_files(domain, mapping, as_json=as_json, strict=strict)
        return
    inputs = {"profile": profile or [], "status": status or [], "context": context or [],
              "observations": observations or []}
    run_validate(domain, inputs, as_json=as_json, reasoner=reasoner, shapes=shapes,
                 strict=strict, free_contexts=free_contexts)


def explain_command(
    profile: Annotated[Path, typer.Option(help="Ethical profile (.ttl, .jsonld, .json).")],
    context: Annotated[Path, typer.Option(help="Context (.ttl, .jsonld, context.json).")],
    status: Annotated[Path | None, typer.Option(help="User status.")] = None,
    observations: Annotated[Path | None, typer.Option(help="Observations (.ttl).")] = None,
    tasks: Annotated[
        list[str] | None,
        typer.Option("--tasks", "--task", help="Contended task (IRI, prefix:name or name)."),
    ] = None,
    domain: FilesOption = None,
    as_json: JsonOption = False,
    rules: RulesOption = [],  # noqa: B006
    shapes: ShapesOption = [],  # noqa: B006
    free_contexts: FreeContextsOption = False,
    require_active_profile: RequireActiveOption = False,
) -> None:
    """Show what the robot infers: context, conditions, active profile and graded set.

    SHACL warnings of the files and a missing active profile are
    reported as warnings (on stderr, and as "warnings" with --json);
    --require-active-profile makes a missing one exit 1.
    """
    situation = _situation(domain, profile, status, context, observations, rules,
                           shapes, free_contexts)
    data = _explanation(situation, tasks)
    warnings = warning_lines(
        (situation.profile, situation.status, situation.context, situation.observations),
        [(situation.profile.source, situation)], domain=situation.domain,
    )
    if not data["contended_tasks"]:
        warnings.append(no_contended_task(situation.domain))
    data["warnings"] = warnings
    if as_json:
        _echo_json(data)
    else:
        _print_explanation(data)
        print_warnings(warnings)
    if require_active_profile and situation.active_profile is None:
        raise typer.Exit(EXIT_INVALID)


def import_command(
    files: Annotated[list[Path], typer.Argument(help="RobEthiChor-ROS JSON files.")],
    out: Annotated[Path | None, typer.Option("--out", help="Write <stem>.ttl here.")] = None,
    output: Annotated[
        Path | None, typer.Option("-o", "--output", help="One Turtle file.")
    ] = None,
    domain: FilesOption = None,
    base: Annotated[str | None, typer.Option(help="Base IRI for minted nodes.")] = None,
    force: Annotated[bool, typer.Option(
        "--force", help="Overwrite existing output files (an input file never).")] = False,
    shapes: ShapesOption = [],  # noqa: B006
    free_contexts: FreeContextsOption = False,
) -> None:
    """Convert RobEthiChor-ROS JSON files to validated Turtle.

    Nothing is written until every input converted and validated. An
    existing output is kept unless --force; two inputs with the same name
    get their folder's name in front; writing over an input is refused.
    """
    _import(files, out, output, domain, base, force=force, shapes=shapes,
            free_contexts=free_contexts)


def register(app: typer.Typer) -> None:
    """Add ``validate``, ``explain``, ``import`` and ``export legacy`` to ``app``."""
    from ._export_cmds import export_legacy_command

    app.command("validate")(validate_command)
    app.command("explain")(explain_command)
    app.command("import")(import_command)
    export = typer.Typer(help="Export to other formats.", no_args_is_help=True)
    app.add_typer(export, name="export")
    export.command("legacy")(export_legacy_command)
