"""The REST connector: how the user's companion app (or curl) talks to one robot.

Routes (all but ``GET /health`` need ``Authorization: Bearer <token>``):

* ``PUT /profile``, ``PUT /status``, ``PUT /context`` — a document in Turtle
  (``text/turtle``), JSON-LD (``application/ld+json``) or the paper's JSON
  (``application/json``). SHACL-validated; 422 with the report when it does
  not conform, 400 when it cannot be parsed, 415 for another media type. A
  rejected upload changes nothing: the previous document stays in force.
* ``POST /observations`` — observations of the robot's surroundings (same
  media types); the Ethical Context Manager infers the context from them.
* ``POST /goal`` — ``{"goal": name}``: the Mission Controller plans it.
* ``POST /negotiations`` — ``{"peer", "tasks"?, "resource"?, "strategy"?,
  "arrival"?, "timeout"?}``: negotiate now; answers the outcome.
* ``GET /context``, ``GET /profile/active``, ``GET /negotiations/{id}``,
  ``GET /negotiations`` (ids and drop counters), ``GET /health`` (without the
  token only ``{"status": "ok"}``; with it readiness, whether sessions are
  authenticated, peers and drop counters by reason),
  ``GET /openapi.json`` (the OpenAPI document, behind the token too).
* ``PUT /party`` — only when the agent runs with ``--experiments``: a party
  computed elsewhere (graded weights and conditions), for
  ``experiment ... --transport zenoh``.

Bodies are capped (``max_body`` bytes, 413 beyond it), checked on the
``Content-Length`` header and again on the bytes actually streamed, so a
chunked upload cannot get around the cap; a body is never read before the
token is checked, and must arrive within ``BODY_TIMEOUT`` (else 408). The
server closes connections that send no request head within
``HEADER_TIMEOUT`` and keeps few idle ones (``server_limits``).
Handlers never log bodies; the uvicorn access log (on stderr) shows methods
and paths only.
"""

from __future__ import annotations

import asyncio
import hmac
import json
from collections.abc import Callable, Sequence
from typing import Annotated, Any

from fastapi import Depends, FastAPI, HTTPException, Request
from fastapi.concurrency import run_in_threadpool
from fastapi.responses import JSONResponse
from fastapi.security import HTTPAuthorizationCredentials, HTTPBearer
from pydantic import BaseModel, Field
from uvicorn.protocols.http.h11_impl import H11Protocol

from robethichor._errors import InputError, InvalidInputError, RobEthiChorError

from ._agent import Agent, DocumentKind, MediaType

__all__ = ["DEFAULT_MAX_BODY", "Mount", "create_app", "server_limits"]

#: 1 MiB: a scalability status with 300 conditions in Turtle is about 100 KiB.
DEFAULT_MAX_BODY = 1024 * 1024

#: A hook that adds routes to the connector: ``mount(api, agent, guard)``, where
#: ``guard`` is the dependency list that demands the bearer token. The CLI
#: passes RobEthiApp's ``include_app``; the agent layer does not know the app.
Mount = Callable[[FastAPI, Agent, list[Any]], None]


class GoalRequest(BaseModel):
    goal: str = Field(description="the goal's name, e.g. reach-gate or reach-ward")
    parameters: dict[str, str] = Field(default_factory=dict)


class NegotiationRequest(BaseModel):
    peer: str = Field(description="the other robot's agent name")
    tasks: list[str] | None = Field(
        default=None, description="contended task IRIs; default: the mission's or the domain's"
    )
    resource: str | None = Field(default=None, description="the contended resource, e.g. elevator")
    strategy: str | None = Field(default=None, description="declared, minimal, maximal, batch:K")
    arrival: float | None = Field(
        default=None, description="when this robot reached the resource (epoch seconds)"
    )
    timeout: float | None = Field(default=None, gt=0, le=600,
                                  description="bound of this negotiation, seconds")


_BEARER = HTTPBearer(auto_error=False, description="the agent's token (see --token-file)")
_Credentials = Annotated[HTTPAuthorizationCredentials | None, Depends(_BEARER)]


class _BodyLimit:
    """ASGI middleware: the token first, then 413 when a body is larger than ``limit`` bytes.

    Nothing is buffered here: a request with a body and without the right
    bearer token is answered 401 before a byte of the body is read (except on
    the app's own ``/app`` pages, which use their paired-session cookie), and
    the size is counted on the bytes the route actually reads, so a chunked
    upload cannot get around the cap either.
    """

    def __init__(self, app: Any, *, limit: int, token: bytes) -> None:
        self.app = app
        self.limit = limit
        self.token = token

    async def __call__(self, scope: dict[str, Any], receive: Any, send: Any) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        has_body = False
        authorization = b""
        for key, value in scope.get("headers", ()):
            if key == b"content-length":
                try:
                    declared = int(value)
                except ValueError:
                    await _plain(send, 400, "bad Content-Length")
                    return
                if declared > self.limit:
                    await _too_large(send, self.limit)
                    return
                has_body = has_body or declared > 0
            elif key == b"transfer-encoding":
                has_body = True
            elif key == b"authorization":
                authorization = value
        path = scope.get("path", "")
        if has_body and not path.startswith(_OWN_AUTH_PREFIXES):
            scheme, _, given = authorization.partition(b" ")
            ok = hmac.compare_digest(given.strip(), self.token)
            if scheme.lower() != b"bearer" or not ok:
                await _plain(send, 401, "missing or wrong bearer token",
                             headers=[(b"www-authenticate", b"Bearer")])
                return
        size = 0
        limit = self.limit
        answered = False
        started = False

        deadline = asyncio.get_running_loop().time() + BODY_TIMEOUT

        async def counted() -> dict[str, Any]:
            nonlocal size, answered
            if answered:
                return {"type": "http.disconnect"}
            left = deadline - asyncio.get_running_loop().time()
            try:
                message = await asyncio.wait_for(receive(), timeout=max(left, 0.001))
            except TimeoutError:
                # A body trickled in too slowly: the connection is not worth holding.
                if not started:
                    await _plain(send, 408, f"request body not received within "
                                 f"{BODY_TIMEOUT:.0f} s")
                answered = True
                return {"type": "http.disconnect"}
            if message.get("type") == "http.request":
                size += len(message.get("body", b""))
                if size > limit:
                    # Answer 413 ourselves and tell the route the client is gone.
                    if not started:
                        await _too_large(send, limit)
                    answered = True
                    return {"type": "http.disconnect"}
            return message

        async def guarded(message: dict[str, Any]) -> None:
            nonlocal started
            if answered:
                return  # the 413 is out; the route's late answer goes nowhere
            started = True
            await send(message)

        try:
            await self.app(scope, counted, guarded)
        except Exception:
            if not answered:
                raise  # a disconnected route may complain; anything else is real


#: Routes that authenticate with something else than the bearer token (the app's
#: paired-session cookie); the middleware leaves their check to them.
_OWN_AUTH_PREFIXES = ("/app",)

#: Limits of the uvicorn server (see ``server_limits``) and of one request body.
HEADER_TIMEOUT = 10.0
BODY_TIMEOUT = 30.0
#: How long a new connection may stay idle before the cap can close it.
_GRACE = 0.25
MAX_CONNECTIONS = 512


def server_limits() -> dict[str, Any]:
    """uvicorn settings that keep the connector reachable under a connection flood.

    * a connection must send a complete request head within ``HEADER_TIMEOUT``
      seconds, and an idle keep-alive connection is closed after 5 s;
    * at most ``MAX_CONNECTIONS`` connections that have not sent a request yet
      are kept: beyond that the oldest idle ones are closed (each after a
      quarter-second grace to send its request head), so 20,000 idle
      connections cost a bounded number of file descriptors and never lock a
      real client out (uvicorn's own ``limit_concurrency`` would answer every
      newcomer 503);
    * incomplete request heads are capped at 16 KiB (h11).
    """
    return {
        "http": _GuardedH11,
        "timeout_keep_alive": 5,
        "h11_max_incomplete_event_size": 16 * 1024,
        "backlog": 1024,
    }


class _GuardedH11(H11Protocol):  # type: ignore[misc]
    """uvicorn's h11 protocol with a header-read deadline and idle-connection eviction.

    Eviction runs a moment later than the connection, never at once: a real
    client's request head is usually already in its socket buffer, and gets
    read before the sweep, so it is never mistaken for an idle flood.
    """

    idle: dict[Any, float] = {}
    sweeping = False

    def connection_made(self, transport: Any) -> None:
        super().connection_made(transport)
        _GuardedH11.idle[self] = self.loop.time()
        if len(_GuardedH11.idle) > MAX_CONNECTIONS and not _GuardedH11.sweeping:
            _GuardedH11.sweeping = True
            self.loop.call_later(_GRACE, _GuardedH11.sweep, self.loop)
        self._head_deadline = self.loop.call_later(HEADER_TIMEOUT, self._head_late)

    @staticmethod
    def sweep(loop: Any) -> None:
        """Close the oldest idle connections beyond the cap (each had its grace)."""
        _GuardedH11.sweeping = False
        while len(_GuardedH11.idle) > MAX_CONNECTIONS:
            oldest, since = next(iter(_GuardedH11.idle.items()))
            if loop.time() - since < _GRACE:
                _GuardedH11.sweeping = True
                loop.call_later(_GRACE, _GuardedH11.sweep, loop)
                return
            _GuardedH11.idle.pop(oldest, None)
            oldest.transport.close()

    def _head_late(self) -> None:
        if self.cycle is None and not self.transport.is_closing():
            self.transport.close()

    def handle_events(self) -> None:
        super().handle_events()
        if self.cycle is not None:
            _GuardedH11.idle.pop(self, None)
            self._head_deadline.cancel()

    def connection_lost(self, exc: Exception | None) -> None:
        _GuardedH11.idle.pop(self, None)
        self._head_deadline.cancel()
        super().connection_lost(exc)


async def _plain(send: Any, status: int, text: str,
                 headers: list[tuple[bytes, bytes]] | None = None) -> None:
    body = json.dumps({"error": text, "detail": text}).encode()
    await send(
        {
            "type": "http.response.start",
            "status": status,
            "headers": [(b"content-type", b"application/json"), (b"connection", b"close"),
                        *(headers or [])],
        }
    )
    await send({"type": "http.response.body", "body": body})


async def _too_large(send: Any, limit: int) -> None:
    await _plain(send, 413, f"request body larger than {limit} bytes")


def _media_type(request: Request) -> MediaType:
    raw = request.headers.get("content-type", "")
    base = raw.split(";", 1)[0].strip().lower()
    try:
        return MediaType(base)
    except ValueError:
        accepted = ", ".join(m.value for m in MediaType)
        raise HTTPException(
            status_code=415, detail=f"unsupported media type {base!r}: use one of {accepted}"
        ) from None


def _report_json(report: object) -> object:
    """The SHACL report as JSON, whatever shape the validator gave it."""
    if report is None:
        return None
    for attribute in ("as_json", "to_json", "as_dict"):
        method = getattr(report, attribute, None)
        if callable(method):
            return method()
    text = getattr(report, "text", None)
    return {"text": str(text if text is not None else report)}


def _error_response(error: RobEthiChorError) -> JSONResponse:
    if isinstance(error, InvalidInputError):
        content: dict[str, Any] = {"error": error.message, "report": _report_json(error.report)}
        return JSONResponse(status_code=422, content=content)
    if isinstance(error, InputError):
        content = {"error": error.message, "source": error.source, "line": error.line,
                   "term": error.term}
        # 400, or what the error says (422 for a document naming another one to load)
        return JSONResponse(status_code=getattr(error, "http_status", 400), content=content)
    status = getattr(error, "http_status", 503)
    return JSONResponse(status_code=status, content={"error": error.message})


def create_app(agent: Agent, *, token: str, max_body: int = DEFAULT_MAX_BODY,
               mounts: Sequence[Mount] = ()) -> Any:
    """The connector ASGI app for ``agent``, guarded by ``token``, bodies up to ``max_body``.

    Each of ``mounts`` adds its routes (the companion app's ``/app``) to the API.
    """
    if not token:
        raise ValueError("the connector needs a non-empty bearer token")
    expected = token.encode()

    def authorized(credentials: _Credentials) -> None:
        given = b"" if credentials is None else credentials.credentials.encode()
        # Compare in constant time; a missing token is compared too (no early exit).
        ok = hmac.compare_digest(given, expected)
        if credentials is None or credentials.scheme.lower() != "bearer" or not ok:
            raise HTTPException(
                status_code=401,
                detail="missing or wrong bearer token",
                headers={"WWW-Authenticate": "Bearer"},
            )

    api = FastAPI(
        title=f"robethichor agent {agent.name}",
        version=agent.version,
        description="RobEthiChor connector: profile, status, context, goal and negotiations "
        "of one robot. Profiles and statuses stay on the robot.",
        # Served below behind the token like every route but /health; no browser UI,
        # which could not send the token when it fetches the document.
        openapi_url=None,
        docs_url=None,
        redoc_url=None,
    )
    guard = [Depends(authorized)]

    @api.get("/openapi.json", dependencies=guard, include_in_schema=False)
    async def openapi_document() -> dict[str, Any]:
        return api.openapi()

    @api.exception_handler(RobEthiChorError)
    async def _robethichor_error(_: Request, error: RobEthiChorError) -> JSONResponse:
        return _error_response(error)

    async def _upload(kind: DocumentKind, request: Request) -> dict[str, Any]:
        media = _media_type(request)
        body = await request.body()
        if not body.strip():
            raise HTTPException(status_code=400, detail=f"empty {kind} document")
        return await run_in_threadpool(agent.upload, kind, body, media)

    @api.put("/profile", dependencies=guard, summary="Upload the user's ethical profile")
    async def put_profile(request: Request) -> dict[str, Any]:
        return await _upload(DocumentKind.PROFILE, request)

    @api.put("/status", dependencies=guard, summary="Upload the user's current status")
    async def put_status(request: Request) -> dict[str, Any]:
        return await _upload(DocumentKind.STATUS, request)

    @api.put("/context", dependencies=guard, summary="Declare the robot's context")
    async def put_context(request: Request) -> dict[str, Any]:
        return await _upload(DocumentKind.CONTEXT, request)

    @api.post("/observations", dependencies=guard, summary="Report observations of the context")
    async def post_observations(request: Request) -> dict[str, Any]:
        return await _upload(DocumentKind.OBSERVATIONS, request)

    @api.post("/goal", dependencies=guard, summary="Select the robot's goal")
    async def post_goal(goal: GoalRequest) -> dict[str, Any]:
        return await run_in_threadpool(agent.set_goal, goal.goal, goal.parameters)

    @api.post("/negotiations", dependencies=guard, summary="Negotiate a contended resource",
              responses={504: {"description": "the peer never answered: the record, with "
                               "\"reason\": \"peer-unreachable\" (the robot waits)"}})
    async def post_negotiation(request: NegotiationRequest) -> Any:
        record = await run_in_threadpool(lambda: agent.negotiate(**request.model_dump()))
        if record.get("reason") == "peer-unreachable":  # no negotiation took place
            return JSONResponse(status_code=504, content=record)
        return record

    @api.get("/negotiations", dependencies=guard, summary="Stored negotiations and drop counters")
    async def list_negotiations() -> dict[str, Any]:
        return await run_in_threadpool(agent.negotiations)

    @api.get("/negotiations/{negotiation_id}", dependencies=guard,
             summary="One negotiation: outcome, redacted transcript, explanation")
    async def get_negotiation(negotiation_id: str) -> dict[str, Any]:
        found = await run_in_threadpool(agent.negotiation, negotiation_id)
        if found is None:
            raise HTTPException(status_code=404, detail=f"no negotiation {negotiation_id!r}")
        return found

    @api.get("/context", dependencies=guard, summary="The inferred context")
    async def get_context() -> dict[str, Any]:
        return await run_in_threadpool(agent.context_json)

    @api.get("/profile/active", dependencies=guard, summary="The active context profile")
    async def get_active() -> dict[str, Any]:
        return await run_in_threadpool(agent.active_json)

    @api.get("/health", summary="Liveness; with the token also readiness, peers and drop "
             "counters")
    async def get_health(credentials: _Credentials) -> dict[str, Any]:
        # Without the token: alive, nothing else (no peer names, no counters).
        given = b"" if credentials is None else credentials.credentials.encode()
        if credentials is None or not hmac.compare_digest(given, expected):
            return {"status": "ok"}
        return await run_in_threadpool(agent.health)

    if agent.experiments:

        @api.put("/party", dependencies=guard,
                 summary="Experiments only: install a precomputed party")
        async def put_party(request: Request) -> dict[str, Any]:
            if _media_type(request) is not MediaType.JSON:
                raise HTTPException(status_code=415, detail="a party is application/json")
            body = await request.body()
            return await run_in_threadpool(agent.set_party_json, body)

    for mount in mounts:  # e.g. RobEthiApp on the same origin: /app and GET /pairing
        mount(api, agent, guard)

    return _BodyLimit(api, limit=max_body, token=expected)
