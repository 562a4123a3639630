"""``validate``, and what every validating command shares besides its options.

The options (``--shapes FILE``, ``--free-contexts``, ``--require-active-profile``)
are declared in ``_options``; here are ``configured`` (the domain a command
validates with, from those options) and the warnings every command prints on
stderr apart from its output. ``validate`` itself lists every SHACL result, the warnings apart,
then which files conform and which do not (see ``_validate``).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING, Any

import typer

from robethichor._errors import EXIT_INVALID

if TYPE_CHECKING:
    from collections.abc import Iterable

    from rich.console import Console

    from robethichor.ontology import (
        Context,
        Domain,
        Names,
        Observations,
        Profile,
        Situation,
        Status,
        Violation,
    )

    #: A loaded document, or None for one a command was not given.
    _Loaded = Profile | Status | Context | Observations | None

__all__ = [
    "configured",
    "no_contended_task",
    "print_warnings",
    "run_validate",
    "warning_lines",
]


def _echo_json(payload: dict[str, Any]) -> None:
    typer.echo(json.dumps(payload, indent=2, ensure_ascii=False))


def _console() -> Console:
    from ._common import console

    return console()


def _short(iri: str | None) -> str:
    from robethichor.ontology import short_name

    return "" if iri is None else short_name(iri)


def configured(domain: Domain, shapes: list[Path] | None, free_contexts: bool) -> Domain:
    """``domain`` validating with the added ``shapes`` (and free context names if asked)."""
    if not shapes and not free_contexts:
        return domain
    return domain.with_shapes(shapes or (), free_context_names=True if free_contexts else None)


def warning_lines(documents: Iterable[_Loaded],
                  situations: Iterable[tuple[str, Situation]] = (),
                  domain: Domain | None = None) -> list[str]:
    """One line per warning of the loaded files and per missing active profile.

    ``domain``'s warnings come first: its SHACL warnings (a condition that
    activates nothing) and its notes (a disposition a legacy task lists
    twice), which ``validate`` lists too; every command that loads a domain
    reports them, so no warning stays with ``validate`` alone.
    """
    lines = []
    if domain is not None:
        for v in domain.warnings:
            focus = v.focus_short or _short(v.focus)
            lines.append(f"{domain.named_files}: {focus} — {v.message}")
    for document in documents:
        if document is None:
            continue
        for v in document.warnings:
            lines.append(f"{document.source}: {v.focus_short or _short(v.focus)} — {v.message}")
    for name, situation in situations:
        mismatch = _two_users(situation)
        if mismatch:
            lines.append(mismatch)
        if situation.active_profile is None:
            lines.append(f"no active profile for {name}: {situation.active_profile_reason}; "
                         "every condition weighs 0")
    return lines


def _two_users(situation: Situation) -> str | None:
    """What to say when the profile and the status name two different users, else None.

    ``--user PROFILE STATUS`` with one user's profile and another's status
    (a slip of the command line) negotiates for neither of them. Only users
    named in a namespace of their own are compared: the paper's JSON and a
    relative IRI name the user after the file (``file:...#user``), so two files
    of one user differ there.
    """
    profile, status = situation.profile, situation.status
    users = (profile.user, status.user)
    if None in users or users[0] == users[1] or any(
            str(u).startswith("file:") for u in users):
        return None
    return (f"{profile.source} is the profile of {_short(profile.user)}, but "
            f"{status.source} is the status of {_short(status.user)}: two different users "
            "(re:profileOf, re:statusOf); give each user's own profile and status")


def no_contended_task(domain: Domain) -> str:
    """What to say when no task is contended: every condition would weigh 0.

    ``negotiate`` refuses to run (exit 1: a negotiation in which nothing
    weighs anything has a meaningless outcome); ``explain`` warns.
    """
    from robethichor.ontology import names_of

    short = names_of(domain).short
    known = ", ".join(sorted(short(t) for t in domain.tasks)) or "none"
    return ("no contended task: no loaded task is marked re:isDefaultContendedTask true, so "
            "every condition weighs 0. Declare one in the domain (ex:myTask a re:Task ; "
            "re:isDefaultContendedTask true .), name one with --tasks TASK (tasks loaded: "
            f"{known}), or load the module that declares them (the paper's tasks: "
            "replication.ttl, or the JSON pair's ethical_implications.json)")


def print_warnings(lines: list[str]) -> None:
    """Warnings go to stderr, apart from the command's output."""
    if not lines:
        return
    err = _console_err()
    for line in lines:
        err.print(f"warning: {line}", markup=False, highlight=False)


def _console_err() -> Console:
    from ._common import console

    return console(stderr=True)


# -- validate -------------------------------------------------------------------

_KINDS = ("profile", "status", "context", "observations")


def run_validate(
    domain_files: list[Path] | None,
    inputs: dict[str, list[Path]],
    *,
    as_json: bool,
    reasoner: bool | None,
    shapes: list[Path] | None,
    strict: bool,
    free_contexts: bool,
) -> None:
    """``robethichor validate``: every SHACL result, file by file, then the verdict.

    Exit 1 when a file does not conform (or, with ``--strict``, has a
    warning), 2 when one cannot be read, 3 when ``--reasoner`` was asked for
    and Java is missing. Without Java and without ``--reasoner``, the OWL
    check of ``--domain`` is skipped with a warning naming ``--no-reasoner``
    and the exit code comes from SHACL alone.
    """
    from robethichor.ontology import (
        check_domain,
        check_files,
        load_domain,
        names_of,
        reports_kept_on_disk,
    )

    repeated: list[str] = []
    domain_files = _once(domain_files, "--domain", repeated) if domain_files else domain_files
    inputs = {kind: _once(paths or [], f"--{kind}", repeated) for kind, paths in inputs.items()}
    domain = configured(load_domain(domain_files or None, validate=False), shapes, free_contexts)
    names = names_of(domain)  # the loaded files' prefixes, ``:`` included
    domain_label = ", ".join(str(p) for p in domain_files) if domain_files else "bundled ontologies"
    if not domain_files and not any(inputs.values()):
        # Nothing named: check what ships -- the bundled ontologies and examples.
        inputs["profile"], inputs["status"], inputs["context"] = _bundled_examples()
    with reports_kept_on_disk():  # the same bytes again: pyshacl's kept verdict (issue 20)
        domain_report = check_domain(domain)  # its shapes and the closed world
        checked = check_files(
            [(kind, path) for kind in _KINDS for path in inputs.get(kind) or []], domain=domain)
    results: list[dict[str, Any]] = [
        {"file": domain_label, **_violation(v, names)}
        for v in (*domain_report.violations, *getattr(domain, "notes", ()))
    ]
    documents = [(None, source) for source, _, _ in checked]
    kinds = [kind for _, kind, _ in checked]
    for source, _, found in checked:
        results.extend({"file": source, **_violation(v, names)} for v in found)
    authoring, skipped = _authoring(domain_files, domain, reasoner)
    errors = [r for r in results if r["severity"] == "Violation"]
    warnings = [r for r in results if r["severity"] != "Violation"]
    owl_ok = authoring is None or (authoring["consistent"] and not authoring["unsatisfiable"])
    failing = {r["file"] for r in errors}
    warned = {r["file"] for r in warnings}
    files = [domain_label, *(source for _, source in documents)]
    status = [
        {"file": f, "kind": "domain" if f == domain_label else kinds[i - 1],
         # With --strict a warned file is refused: it counts as not conforming.
         "conforms": f not in failing and (f != domain_label or owl_ok)
                     and not (strict and f in warned),
         "warnings": sum(1 for w in warnings if w["file"] == f)}
        for i, f in enumerate(files)
    ]
    conforms = not errors and owl_ok and not (strict and warned)
    notes = [*repeated, *([skipped] if skipped else [])]
    if as_json:
        _echo_json({"conforms": conforms, "strict": strict, "files": status,
                    "violations": errors, "warnings": warnings, "authoring": authoring,
                    "notes": notes})
    else:
        _print_validation(status, errors, warnings, authoring, notes, strict=strict)
    if not conforms:
        raise typer.Exit(EXIT_INVALID)


def _once(paths: list[Path], option: str, repeated: list[str]) -> list[Path]:
    """``paths`` with each file once: a file named twice is checked and listed once.

    Two spellings of one file (``a.ttl``, ``./a.ttl``) are the same file; a
    note in ``repeated`` says which was given more than once.
    """
    kept: dict[Path, Path] = {}
    counts: dict[Path, int] = {}
    for path in paths:
        key = path.resolve() if path.exists() else path
        kept.setdefault(key, path)
        counts[key] = counts.get(key, 0) + 1
    repeated.extend(f"{kept[key]} was given {n} times as {option}: checked once"
                    for key, n in counts.items() if n > 1)
    return list(kept.values())


def _authoring(domain_files: list[Path] | None, domain: Domain,
               reasoner: bool | None) -> tuple[dict[str, Any] | None, str | None]:
    """The OWL check of ``--domain`` (HermiT): run, or skipped with the reason."""
    if not domain_files or reasoner is False:
        return None, None
    from robethichor.ontology import java_available

    if reasoner is None and not java_available():
        return None, ("OWL check skipped: Java was not found (HermiT runs on the JVM); the "
                      "SHACL results above are complete. Pass --no-reasoner to skip the OWL "
                      "check without this note, or install Java to run it")
    from robethichor.ontology import check_consistency

    rdf_files = [p for p in domain_files if p.suffix.lower() != ".json"]
    report = check_consistency(rdf_files if rdf_files else domain.graph)
    return {"consistent": report.consistent, "unsatisfiable": list(report.unsatisfiable),
            "message": report.message}, None


def _bundled_examples() -> tuple[list[Path], list[Path], list[Path]]:
    """The bundled replication personas and contexts (``examples/replication``)."""
    from robethichor._resources import data_dir

    root = data_dir("examples") / "replication"
    return (
        sorted(root.glob("personas/*/ethic_profiles.ttl")),
        sorted(root.glob("personas/*/user_status_*.ttl")),
        sorted(root.glob("*/context.ttl")),
    )


def _violation(v: Violation, names: Names) -> dict[str, Any]:  # Any: JSON values
    # A result the loader wrote with its document's prefixes (focus_short set)
    # is kept as written; any other gets the domain files' prefixes here.
    written = getattr(v, "focus_short", None) is not None
    value_short = getattr(v, "value_short", None)
    return {
        "focus": v.focus,
        "path": v.path,
        "value": v.value,
        "constraint": v.constraint,
        "message": v.message if written else names.text(v.message),
        "severity": v.severity,
        "focus_short": v.focus_short if written else names.short(v.focus),
        "value_short": value_short if written or v.value is None else names.short(v.value),
    }


def _print_validation(
    files: list[dict[str, Any]], errors: list[dict[str, Any]], warnings: list[dict[str, Any]],
    authoring: dict[str, Any] | None, notes: list[str], *, strict: bool = False,
) -> None:
    # One line per result (file: term - constraint - message), not a table:
    # long file names and IRIs stay whole, so they can be copied and grepped.
    # Violations first, then the warnings apart, then which file conforms.
    # Terms are written with the prefixes of the loaded files (``_violation``).
    console = _console()

    def line(v: dict[str, Any], marker: str) -> str:
        return f"{v['file']}: {marker}{v['focus_short']} — {v['constraint']} — {v['message']}"

    for v in errors:
        console.print(line(v, ""), markup=False, highlight=False)
    if warnings:
        how = ("refused: --strict" if strict
               else "reported, not refused; --strict refuses them")
        console.print(f"{len(warnings)} warning(s) ({how}):", markup=False)
        for v in warnings:
            console.print("  " + line(v, "[warning] "), markup=False, highlight=False)
    if authoring is not None:
        console.print(f"OWL authoring check: {authoring['message']}", markup=False)
    for note in notes:
        console.print(f"warning: {note}", markup=False, highlight=False)
    good = [f for f in files if f["conforms"]]
    bad = [f for f in files if not f["conforms"]]
    for title, group in (("conforms", good), ("does not conform", bad)):
        if group:
            console.print(f"{title} ({len(group)}):", markup=False)
            for f in group:
                refused = ", refused by --strict" if strict else ""
                extra = f" ({f['warnings']} warning(s){refused})" if f["warnings"] else ""
                console.print(f"  {f['file']}{extra}", markup=False, highlight=False)
    verdict = "conforms" if not bad else "does not conform"
    console.print(f"{verdict}: {len(good)} of {len(files)} files conform", markup=False)
