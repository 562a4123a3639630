"""One exception base for everything a user can cause, with the exit code the CLI uses.

Exit codes (documented in the README and used by every command):

* 0 — success (a negotiation without agreement is still a success);
* 1 — the input was read but does not conform (SHACL violations, an ambiguous
  active profile, an inconsistent ontology);
* 2 — an input cannot be read or parsed (missing file, malformed Turtle or JSON,
  a value of the wrong type), or the command line itself is wrong;
* 3 — a runtime failure outside the user's data (network, peer, timeout).

The shell (``robethichor.cli``) adds 130 for Ctrl-C and 141 when stdout's reader
went away; neither says anything about the input.

Every message carries the offending value: the file, the line when known, and
the term, so that nobody has to read a traceback to find their mistake.
"""

from __future__ import annotations

from pathlib import Path

__all__ = [
    "EXIT_INVALID",
    "EXIT_OK",
    "EXIT_RUNTIME",
    "EXIT_UNREADABLE",
    "InputError",
    "InvalidInputError",
    "RobEthiChorError",
    "RuntimeFailure",
]

EXIT_OK = 0
EXIT_INVALID = 1
EXIT_UNREADABLE = 2
EXIT_RUNTIME = 3


class RobEthiChorError(Exception):
    """Base of every error robethichor raises on purpose.

    ``exit_code`` tells the command line how to end; library users can catch
    this one class and print ``str(error)``.
    """

    exit_code: int = EXIT_RUNTIME

    def __init__(self, message: str) -> None:
        super().__init__(message)
        self.message = message


class InputError(RobEthiChorError):
    """A file or value cannot be read or parsed (exit code 2).

    ``source`` names the file (or ``"<stdin>"``, ``"request body"``), ``line``
    the line when the parser reports one, ``term`` the value at fault.
    """

    exit_code = EXIT_UNREADABLE

    def __init__(
        self,
        message: str,
        *,
        source: str | Path | None = None,
        line: int | None = None,
        term: str | None = None,
    ) -> None:
        self.source = str(source) if source is not None else None
        self.line = line
        self.term = term
        where = ""
        if self.source is not None:
            where = self.source if line is None else f"{self.source}:{line}"
            where += ": "
        super().__init__(f"{where}{message}")


class InvalidInputError(RobEthiChorError):
    """Input was read but breaks a rule of the model (exit code 1).

    Carries an optional ``report`` (for SHACL, a ``ValidationReport``) so a
    caller can show every violation, not only the first.
    """

    exit_code = EXIT_INVALID

    def __init__(self, message: str, *, report: object | None = None) -> None:
        super().__init__(message)
        self.report = report


class RuntimeFailure(RobEthiChorError):
    """Something outside the user's data failed: network, peer, timeout (exit code 3)."""

    exit_code = EXIT_RUNTIME
