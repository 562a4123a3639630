"""Pairing a phone with a robot: single-use codes, sessions and their CSRF tokens.

The operator (who holds the agent's bearer token) asks ``GET /pairing`` for a
pairing URL, or reads the one the agent prints when it starts; the user scans
it. The code in that URL is random (128 bits), valid once and for
``code_ttl`` seconds. Redeeming it opens a session: a random id in an
HttpOnly, SameSite=Strict cookie and a CSRF token the pages put in every form.
The bearer token never reaches the browser: the app calls the agent in
process. Everything lives in memory: a restarted robot forgets its sessions,
which is what a robot handed to the next traveller should do anyway.
"""

from __future__ import annotations

import hashlib
import hmac
import io
import secrets
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import segno

__all__ = ["CODE_TTL", "SESSION_TTL", "PairingStore", "Session", "qr_svg", "qr_terminal"]

#: A pairing code is valid for five minutes: long enough to find the phone.
CODE_TTL = 300.0
#: A session ends after twelve hours without a request: a day's trip.
SESSION_TTL = 12 * 3600.0


def _digest(secret: str) -> str:
    """What the store keeps of a code or session id: a memory dump reveals no live secret."""
    return hashlib.sha256(secret.encode()).hexdigest()


@dataclass
class Session:
    """One paired browser: its CSRF token, language and when it was last seen."""

    csrf: str
    created: float
    seen: float
    lang: str | None = None
    notices: list[str | tuple[str, str]] = field(default_factory=list)  # key, or (key, text)


class PairingStore:
    """Codes and sessions of one robot (thread-safe; ``clock`` is injectable for tests)."""

    def __init__(self, *, code_ttl: float = CODE_TTL, session_ttl: float = SESSION_TTL,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.code_ttl = code_ttl
        self.session_ttl = session_ttl
        self._clock = clock
        self._lock = threading.Lock()
        self._codes: dict[str, float] = {}  # digest -> expiry
        self._sessions: dict[str, Session] = {}  # digest -> session

    def new_code(self) -> tuple[str, float]:
        """A fresh single-use code and the seconds it stays valid."""
        code = secrets.token_urlsafe(16)
        now = self._clock()
        with self._lock:
            self._codes = {d: e for d, e in self._codes.items() if e > now}
            self._codes[_digest(code)] = now + self.code_ttl
        return code, self.code_ttl

    def code_is_valid(self, code: str) -> bool:
        """Whether ``code`` could be redeemed now (does not use it up)."""
        with self._lock:
            expiry = self._codes.get(_digest(code))
        return expiry is not None and expiry > self._clock()

    def redeem(self, code: str) -> tuple[str, Session] | None:
        """Use ``code`` up and open a session; ``None`` when unknown, used or expired."""
        with self._lock:
            expiry = self._codes.pop(_digest(code), None)
            if expiry is None or expiry <= self._clock():
                return None
            sid = secrets.token_urlsafe(32)
            now = self._clock()
            session = Session(csrf=secrets.token_urlsafe(32), created=now, seen=now)
            self._sessions[_digest(sid)] = session
            return sid, session

    def session(self, sid: str | None) -> Session | None:
        """The live session of cookie value ``sid`` (touched), else ``None``."""
        if not sid:
            return None
        key = _digest(sid)
        now = self._clock()
        with self._lock:
            found = self._sessions.get(key)
            if found is None:
                return None
            if now - found.seen > self.session_ttl:
                del self._sessions[key]
                return None
            found.seen = now
            return found

    @staticmethod
    def csrf_ok(session: Session, given: str | None) -> bool:
        """Constant-time comparison of the form's token with the session's."""
        return given is not None and hmac.compare_digest(given.encode(), session.csrf.encode())

    def end(self, sid: str | None) -> None:
        """Unpair: the session is gone; its cookie opens nothing any more."""
        if sid:
            with self._lock:
                self._sessions.pop(_digest(sid), None)

    def end_all(self) -> None:
        """Every session and every unused code is gone ("delete everything")."""
        with self._lock:
            self._sessions.clear()
            self._codes.clear()

    @property
    def sessions(self) -> int:
        with self._lock:
            return len(self._sessions)


def qr_svg(url: str) -> str:
    """The pairing URL as an SVG QR code (segno; dark on light, for any phone camera)."""
    out = io.BytesIO()
    segno.make(url, error="m").save(out, kind="svg", scale=4, border=4, xmldecl=False,
                                   svgns=True, title="pairing code")
    return out.getvalue().decode()


def qr_terminal(url: str) -> str:
    """The pairing URL as a QR code drawn with block characters, for the agent's terminal."""
    out = io.StringIO()
    segno.make(url, error="m").terminal(out=out, compact=True, border=2)
    return out.getvalue()
