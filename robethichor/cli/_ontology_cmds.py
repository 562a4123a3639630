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
from typing import Annotated, Any

import typer

from robethichor._errors import EXIT_INVALID, InputError, InvalidInputError

from ._common import RulesOption

__all__ = ["register"]

_Files = Annotated[list[Path] | None, typer.Option(show_default=False)]


def _echo_json(payload: dict[str, Any]) -> None:
    typer.echo(json.dumps(payload, indent=2, ensure_ascii=False))


def _console():  # type: ignore[no-untyped-def]
    from ._common import console

    return console()


def _short(iri: str | None) -> str:
    from robethichor.ontology._selection import short_name

    return "" if iri is None else short_name(iri)


# -- validate -------------------------------------------------------------------


def _validate(
    domain_files: list[Path] | None,
    profiles: list[Path] | None,
    statuses: list[Path] | None,
    contexts: list[Path] | None,
    observations: list[Path] | None,
    as_json: bool,
    reasoner: bool,
) -> None:
    from robethichor.ontology import load_domain, validate
    from robethichor.ontology._loading import _read, validate_graphs

    domain = load_domain(domain_files or None, validate=False)
    domain_label = ", ".join(str(p) for p in domain_files) if domain_files else "bundled ontologies"
    if not (domain_files or profiles or statuses or contexts or observations):
        # Nothing named: check what ships -- the bundled ontologies and examples.
        profiles, statuses, contexts = _bundled_examples()
    domain_report = validate(domain.graph)
    documents = []
    for kind, paths in (
        ("profile", profiles),
        ("status", statuses),
        ("context", contexts),
        ("observations", observations),
    ):
        for path in paths or []:
            graph, _ = _read(path, kind, domain=domain, base=None)
            if kind == "observations":  # the context's class may come from the context
                from robethichor.ontology._observations import as_validated

                graph = as_validated(graph, domain.graph)
            documents.append((graph, str(path)))
    violations: list[dict[str, Any]] = []
    for v in domain_report.violations:
        violations.append({"file": domain_label, **_violation(v)})
    if documents and domain_report.conforms:
        try:
            validate_graphs(documents, domain=domain)
        except InvalidInputError as error:
            owners = _owners(documents)
            for v in error.report.violations:  # type: ignore[union-attr]
                violations.append({"file": owners.get(v.focus, domain_label), **_violation(v)})
    authoring = None
    if domain_files and reasoner:
        from robethichor.ontology import check_consistency

        rdf_files = [p for p in domain_files if p.suffix.lower() != ".json"]
        report = check_consistency(rdf_files if rdf_files else domain.graph)
        authoring = {
            "consistent": report.consistent,
            "unsatisfiable": list(report.unsatisfiable),
            "message": report.message,
        }
    errors = [v for v in violations if v["severity"] == "Violation"]
    conforms = not errors and (authoring is None or (
        authoring["consistent"] and not authoring["unsatisfiable"]
    ))
    files = [domain_label, *(source for _, source in documents)]
    if as_json:
        _echo_json(
            {"conforms": conforms, "files": files, "violations": violations,
             "authoring": authoring}
        )
    else:
        from robethichor.ontology._names import names_of

        _print_validation(files, violations, authoring, conforms, names_of(domain))
    if not conforms:
        raise typer.Exit(EXIT_INVALID)


def _bundled_examples() -> tuple[list[Path], list[Path], list[Path]]:
    """The bundled replication personas and contexts (``examples/replication``)."""
    from robethichor._resources import data_dir

    root = data_dir("examples") / "replication"
    return (
        sorted(root.glob("personas/*/ethic_profiles.ttl")),
        sorted(root.glob("personas/*/user_status_*.ttl")),
        sorted(root.glob("*/context.ttl")),
    )


def _owners(documents: list) -> dict[str, str]:
    owners: dict[str, str] = {}
    for graph, source in documents:
        for subject in set(graph.subjects()):
            owners.setdefault(str(subject), source)
    return owners


def _violation(v: Any) -> dict[str, Any]:
    return {
        "focus": v.focus,
        "path": v.path,
        "value": v.value,
        "constraint": v.constraint,
        "message": v.message,
        "severity": v.severity,
    }


def _print_validation(
    files: list[str], violations: list[dict[str, Any]], authoring: dict | None, conforms: bool,
    names: Any = None,
) -> None:
    # One line per violation (file: term - constraint - message), not a table:
    # long file names and IRIs stay whole, so they can be copied and grepped.
    # Terms are shortened with the prefixes of the loaded files (``names``).
    console = _console()
    short = names.short if names is not None else _short
    for v in violations:
        marker = "" if v["severity"] == "Violation" else f"[{v['severity'].lower()}] "
        message = names.text(v["message"]) if names is not None else v["message"]
        console.print(
            f"{v['file']}: {marker}{short(v['focus'])} — {v['constraint']} — {message}",
            markup=False, highlight=False,
        )
    if authoring is not None:
        console.print(f"OWL authoring check: {authoring['message']}", markup=False)
    verdict = "conforms" if conforms else "does not conform"
    if len(files) > 6:  # the bundled examples: one line per file
        console.print(f"{verdict}: {files[0]} and {len(files) - 1} files:", markup=False)
        for name in files[1:]:
            console.print(f"  {name}", markup=False, highlight=False)
    else:
        console.print(f"{verdict}: {', '.join(files)}", markup=False, highlight=False)


# -- explain --------------------------------------------------------------------


def _situation(
    domain_files: list[Path] | None,
    profile: Path,
    status: Path | None,
    context: Path,
    observations: Path | None,
    rules: list[Path] | None = None,
):  # type: ignore[no-untyped-def]
    from robethichor.ontology import (
        Situation,
        load_context,
        load_observations,
        load_profile,
        load_status,
    )

    from ._common import domain_for

    domain = domain_for(domain_files, rules)
    return Situation(
        domain,
        profile=load_profile(profile, domain=domain),
        status=None if status is None else load_status(status, domain=domain),
        context=load_context(context, domain=domain),
        observations=None if observations is None else load_observations(
            observations, domain=domain
        ),
    )


def _explanation(situation: Any, tasks: list[str] | None) -> dict[str, Any]:
    from robethichor.ontology._names import names_of, party_label

    from ._common import contended

    task_iris, task_listing = contended(situation.domain, tasks)
    graded = situation.graded_set(task_iris)
    inferred_classes = {
        i.object: i.rule for i in situation.inferences if i.predicate.endswith("#type")
    }
    own = {c.term for c in situation.conditions}
    active = situation.active_profile
    return {
        "context": {
            "iri": situation.context.iri,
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
        "active_profile": None if active is None else {
            "context_profile": active.context_profile,
            "context_class": active.context_class,
        },
        "active_profile_reason": situation.active_profile_reason,
        "tasks": sorted(graded.tasks),
        "contended_tasks": task_listing,
        "prefixes": dict(names_of(situation.domain).prefixes),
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

    from robethichor.ontology._names import Names

    from ._common import task_lines

    names = Names(data["prefixes"].items())
    _short = names.short  # the prefixes of the loaded files, the author's included
    console = _console()
    ctx = data["context"]
    console.print(f"[bold]Context[/bold] {_short(ctx['iri'])}")
    for c in ctx["classes"]:
        how = f"inferred by {_short(c['inferred_by'])}" if c["inferred_by"] else "asserted"
        console.print(f"  class {_short(c['class'])} ({how})", markup=False)
    for prop, values in ctx["attributes"].items():
        console.print(f"  {_short(prop)} = {', '.join(values)}", markup=False)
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
        console.print("[bold]Active profile[/bold]: none", highlight=False)
    else:
        console.print(
            f"[bold]Active profile[/bold]: {_short(active['context_profile'])} "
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


def _import(files: list[Path], out_dir: Path | None, out_file: Path | None,
            domain_files: list[Path] | None, base: str | None) -> None:
    from rdflib import Graph

    from robethichor.ontology import load_domain, validate
    from robethichor.ontology._legacy import (
        activations_to_rdf,
        context_to_rdf,
        domain_to_rdf,
        implications_to_rdf,
        json_kind,
        profile_to_rdf,
        read_json,
        status_to_rdf,
    )
    from robethichor.ontology._loading import validate_graphs
    from robethichor.ontology._namespaces import bind_all

    if out_dir is not None and out_file is not None:
        raise InputError("give either --out DIR or -o FILE, not both", term="--out")
    if out_dir is None and out_file is None and len(files) > 1:
        raise InputError("several files need --out DIR (or -o FILE to merge them)", term="--out")
    domain = load_domain(domain_files or None)
    outputs: list[tuple[Path, Graph]] = []
    for path in files:
        if path.suffix.lower() != ".json":
            raise InputError("import reads RobEthiChor-ROS .json files", source=path)
        data = read_json(path)
        kind = json_kind(data, path)
        file_base = None if base is None else f"{base.rstrip('#/')}/{path.stem}#"
        if kind == "profile":
            graph = profile_to_rdf(data, path, domain=domain, base=file_base)[0]  # type: ignore[arg-type]
        elif kind == "status":
            graph = status_to_rdf(data, path, domain=domain, base=file_base)[0]  # type: ignore[arg-type]
        elif kind == "context":
            graph = context_to_rdf(data, path, domain=domain, base=file_base)[0]  # type: ignore[arg-type]
        else:
            graph = bind_all(Graph())
            convert = activations_to_rdf if kind == "activations" else implications_to_rdf
            convert(graph, data, path, domain=domain)  # type: ignore[arg-type]
            domain_to_rdf(graph)
            report = validate(graph) if kind == "activations" else None
            if report is not None and not report.conforms:
                text = report.text(source=str(path))
                raise InvalidInputError(f"{path}: does not conform:\n{text}", report=report)
            outputs.append((path, graph))
            continue
        validate_graphs([(graph, str(path))], domain=domain)
        outputs.append((path, graph))
    if out_file is not None:
        merged = bind_all(Graph())
        for _, graph in outputs:
            merged += graph
        _write(out_file, merged)
    elif out_dir is not None:
        out_dir.mkdir(parents=True, exist_ok=True)
        for path, graph in outputs:
            _write(out_dir / (path.stem + ".ttl"), graph)
    else:
        typer.echo(outputs[0][1].serialize(format="turtle"))


def _write(target: Path, graph: Any) -> None:
    try:
        target.write_text(graph.serialize(format="turtle"), encoding="utf-8")
    except OSError as error:
        raise InputError(f"cannot write: {error}", source=target) from None


# -- export legacy --------------------------------------------------------------


# (export legacy lives in _export_cmds: the active profile, the domain files, the
# profile and status as the ROS connector takes them, --as-task.)


def _write_text(target: Path, text: str) -> None:
    try:
        target.write_text(text, encoding="utf-8")
    except OSError as error:
        raise InputError(f"cannot write: {error}", source=target) from None


# -- registration ---------------------------------------------------------------


def register(app: typer.Typer) -> None:
    """Add ``validate``, ``explain``, ``import`` and ``export legacy`` to ``app``."""

    @app.command("validate")
    def validate_cmd(
        domain: _Files = None,
        profile: _Files = None,
        status: _Files = None,
        context: _Files = None,
        observations: _Files = None,
        as_json: Annotated[bool, typer.Option("--json", help="One JSON object on stdout.")] = False,
        reasoner: Annotated[
            bool, typer.Option(help="With --domain, also run the OWL reasoner (HermiT, Java).")
        ] = True,
    ) -> None:
        """Check ontologies, profiles, statuses, contexts, observations (SHACL; OWL: --domain).

        With no option at all, checks the bundled ontologies and the bundled
        examples (the ten replication personas and their contexts).

        Exit 0 when everything conforms, 1 with a report (file, term,
        constraint, message) when not, 2 when a file cannot be read.
        """
        _validate(domain, profile, status, context, observations, as_json, reasoner)

    @app.command("explain")
    def explain_cmd(
        profile: Annotated[Path, typer.Option(help="Ethical profile (.ttl, .jsonld, .json).")],
        context: Annotated[Path, typer.Option(help="Context (.ttl, .jsonld, context.json).")],
        status: Annotated[Path | None, typer.Option(help="User status.")] = None,
        observations: Annotated[Path | None, typer.Option(help="Observations (.ttl).")] = None,
        tasks: Annotated[
            list[str] | None,
            typer.Option("--tasks", "--task", help="Contended task (IRI, prefix:name or name)."),
        ] = None,
        domain: _Files = None,
        as_json: Annotated[bool, typer.Option("--json", help="One JSON object on stdout.")] = False,
        rules: RulesOption = [],  # noqa: B006
    ) -> None:
        """Show what the robot infers: context, conditions, active profile and graded set."""
        situation = _situation(domain, profile, status, context, observations, rules)
        data = _explanation(situation, tasks)
        if as_json:
            _echo_json(data)
        else:
            _print_explanation(data)

    @app.command("import")
    def import_cmd(
        files: Annotated[list[Path], typer.Argument(help="RobEthiChor-ROS JSON files.")],
        out: Annotated[Path | None, typer.Option("--out", help="Write <stem>.ttl here.")] = None,
        output: Annotated[
            Path | None, typer.Option("-o", "--output", help="One Turtle file.")
        ] = None,
        domain: _Files = None,
        base: Annotated[str | None, typer.Option(help="Base IRI for minted nodes.")] = None,
    ) -> None:
        """Convert RobEthiChor-ROS JSON files to validated Turtle."""
        _import(files, out, output, domain, base)

    export = typer.Typer(help="Export to other formats.", no_args_is_help=True)
    app.add_typer(export, name="export")

    @export.command("legacy")
    def export_legacy_cmd(
        domain: _Files = None,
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
    ) -> None:
        """The RobEthiChor-ROS JSON: active profile, domain files, profile and status uploads.

        With --out DIR: disposition_activation.json, ethical_implications.json,
        and with --profile ethic_profiles.json (the ROS connector's POST /profile
        body), with --status user_status.json (its POST /status body).
        """
        from ._export_cmds import export_legacy

        export_legacy(domain_files=domain, profile=profile, status=status, context=context,
                      observations=observations, out_file=output, out_dir=out, tasks=tasks,
                      as_task=as_task, rules=rules)
