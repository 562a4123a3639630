"""``robethichor audit``: check, read and export a robot's records file as a third party.

* ``audit verify FILE --trust DIR`` checks every record's signature, the hash
  chain, the checkpoints retention left and both signatures of every
  co-signed outcome. Exit 0 when all hold; 1 with the first broken link
  (``record N: what``) and the number of problems; 2 when the file or the
  trust folder cannot be read.
* ``audit show FILE [--session ID]`` prints the negotiations with their
  explanation and whether their outcome is co-signed; with ``--session`` one
  negotiation in full: the record, this robot's own disclosures and the
  co-signed statement.
* ``audit export FILE --as prov`` writes W3C PROV-O (Turtle, or JSON-LD with
  ``--format json-ld``) on stdout or to ``--out FILE``.

Nothing here changes the file (it is opened read-only), so an auditor can run
it on a copy or beside a running agent.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated, Any

import typer

from robethichor._errors import InputError

__all__ = ["register"]

audit_app = typer.Typer(
    name="audit", no_args_is_help=True,
    help="Check, read and export a robot's negotiation records (agent --records).",
)


def register(app: typer.Typer) -> None:
    """Add ``audit`` to ``app``."""
    app.add_typer(audit_app, name="audit")


_File = Annotated[Path, typer.Argument(metavar="FILE", help="a records file (agent --records)")]


@audit_app.command("verify")
def verify_command(
    file: _File,
    trust: Annotated[Path, typer.Option("--trust", metavar="DIR", help="folder of the robots' "
                                        "public keys (NAME.pub), as agents use it")],
    json_output: Annotated[bool, typer.Option("--json", help="one JSON object on stdout")
                           ] = False,
) -> None:
    """Check every signature, the hash chain and the checkpoints; print the first broken link."""
    from robethichor.audit import verify
    from robethichor.transport import TrustStore

    verdict = verify(file, TrustStore.load(trust))
    if json_output:
        typer.echo(json.dumps({"file": str(file), "robot": verdict.robot, "ok": verdict.ok,
                               "records": verdict.records, "outcomes": verdict.outcomes,
                               "checkpoints": verdict.checkpoints,
                               "unconfirmed": verdict.unconfirmed,
                               "problems": [str(p) for p in verdict.problems]}))
    elif verdict.ok:
        typer.echo(f"{file}: {verdict.robot}'s {verdict.records} records verify: every "
                   f"signature, every link, {verdict.checkpoints} checkpoint(s) and "
                   f"{verdict.outcomes} co-signed outcome(s)"
                   + (f"; {verdict.unconfirmed} negotiation(s) the peer did not co-sign"
                      if verdict.unconfirmed else ""))
    else:
        more = len(verdict.problems) - 1
        typer.echo(f"{file}: {verdict.problems[0]}"
                   + (f" (and {more} more problem(s))" if more else ""), err=True)
    if not verdict.ok:
        raise typer.Exit(1)


@audit_app.command("show")
def show_command(
    file: _File,
    session: Annotated[str | None, typer.Option("--session", metavar="ID",
                                                help="one negotiation, in full")] = None,
    json_output: Annotated[bool, typer.Option("--json", help="JSON on stdout")] = False,
) -> None:
    """Print the negotiations with their explanation, or one (--session) in full."""
    from robethichor.audit import read_file

    robot, links = read_file(file)
    if session is not None:
        mine = [link for link in links if link.session == session]
        if not mine:
            raise InputError(f"no record of session {session!r}", source=file, term=session)
        shown = [{"seq": link.seq, "kind": link.kind, "recorded_at": link.recorded_at,
                  "body": _body(link.body)} for link in mine]
        if json_output:
            typer.echo(json.dumps({"robot": robot, "session": session, "records": shown}))
            return
        for item in shown:
            typer.echo(_full(item))
        return
    proofs = {link.session for link in links if link.kind == "outcome"}
    rows = [_summary(link.seq, _body(link.body), link.session in proofs)
            for link in links if link.kind == "negotiation"]
    if json_output:
        typer.echo(json.dumps({"robot": robot, "negotiations": rows}))
        return
    typer.echo(f"{file}: robot {robot}, {len(links)} records, {len(rows)} negotiations")
    for row in rows:
        typer.echo(f"#{row['seq']} {row['session']} with {row['peer']}: {row['outcome']}, "
                   f"{row['decision']} ({'co-signed' if row['cosigned'] else 'not co-signed'})"
                   f"\n    {row['explanation']}")


@audit_app.command("export")
def export_command(
    file: _File,
    as_: Annotated[str, typer.Option("--as", metavar="FORMAT", help="prov (W3C PROV-O)")],
    format_: Annotated[str, typer.Option("--format", metavar="SYNTAX",
                                         help="turtle or json-ld")] = "turtle",
    out: Annotated[Path | None, typer.Option("--out", metavar="FILE",
                                             help="write here instead of stdout")] = None,
) -> None:
    """Write the records as W3C PROV-O: activities, both robots, digests, signed outcomes."""
    from robethichor.audit import prov_graph, read_file

    if as_ != "prov":
        raise InputError(f"--as: unknown export {as_!r} (known: prov)", term=as_)
    if format_ not in ("turtle", "json-ld"):
        raise InputError(f"--format: expected turtle or json-ld, got {format_!r}", term=format_)
    robot, links = read_file(file)
    if robot is None:
        raise InputError("the file names no robot", source=file)
    text = prov_graph(robot, links).serialize(format=format_)
    if out is None:
        typer.echo(text)
        return
    try:
        out.write_text(text, encoding="utf-8")
    except OSError as error:
        raise InputError(f"cannot write the export: {error.strerror}", source=out) from None


def _body(text: str) -> dict[str, Any]:
    try:
        data = json.loads(text)
    except ValueError:
        return {"unreadable": text[:200]}
    return data if isinstance(data, dict) else {"unreadable": text[:200]}


def _summary(seq: int, body: dict[str, Any], cosigned: bool) -> dict[str, Any]:
    record = body.get("record", {})
    return {"seq": seq, "session": record.get("id"), "peer": record.get("peer"),
            "outcome": record.get("outcome") or record.get("reason"),
            "decision": record.get("decision"), "explanation": record.get("explanation"),
            "cosigned": cosigned}


def _full(item: dict[str, Any]) -> str:
    from robethichor.audit import record_transcript

    body, kind = item["body"], item["kind"]
    head = f"#{item['seq']} {kind}"
    if kind == "negotiation":
        record = body.get("record", {})
        mine = [f"turn {e.get('turn')}: {', '.join(e.get('disclosed', ())) or 'nothing'}"
                for e in record_transcript(record)
                if e.get("from") == "me" and e.get("kind") == "offer"]
        return "\n".join([
            f"{head}: {record.get('role')} with {record.get('peer')}, "
            f"{record.get('outcome') or record.get('reason')}, {record.get('decision')}, "
            f"{record.get('rounds')} rounds",
            f"    why: {record.get('explanation')}",
            "    our disclosures: " + ("; ".join(mine) if mine else "none"),
        ])
    if kind == "outcome":
        proof = body.get("proof", {})
        return (f"{head} (co-signed by {', '.join(sorted(proof.get('signatures', {})))}):\n"
                f"    {json.dumps(proof.get('statement'), sort_keys=True)}")
    return f"{head}: {json.dumps(body, sort_keys=True)}"
