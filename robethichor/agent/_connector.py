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
  "arrival"?, "timeout"?}``: negotiate now; answers the outcome. With
  ``"resource"`` and no ``"peer"`` (and ``"use_for"?``), join that resource's
  k-party round: answers once the order is known, with ``order``, ``place``,
  the reason of every place and ``holding`` (``_rounds``);
* ``POST /resources/{name}/release`` — stop using the resource and hand it on.
* ``GET /context``, ``GET /profile/active``, ``GET /negotiations/{id}``,
  ``GET /negotiations`` (ids and drop counters), ``GET /health`` (without the
  token only ``{"status": "ok"}``; with it readiness, whether sessions are
  authenticated and in which protocol (``robethichor``, or ``ros-compat``
  under ``agent --ros-compat``), peers and drop counters by reason),
  ``GET /openapi.json`` (the OpenAPI document, behind the token too).
* ``GET /negotiations/{id}/proof`` — the outcome statement both robots signed;
  ``DELETE /negotiations`` — erase every record, in the records file too
  (docs/audit.md).
* ``PUT /party`` — only when the agent runs with ``--experiments``: a party
  computed elsewhere (graded weights and conditions), for
  ``experiment ... --transport zenoh``; checked against the agent's domain
  (``check_party``: 422 naming the unknown term, and the previous party stays).

Every route declares its answer's model (``_schemas``), so ``GET /openapi.json``
describes every answer, errors and the SHACL report included. Routes that
mount from outside the agent layer (RobEthiApp's ``/app``) come in through
``create_app(..., mounts=...)``.

Bodies are capped (``max_body`` bytes, 413 beyond it), checked on the
``Content-Length`` header and again on the bytes actually streamed, so a
chunked upload cannot get around the cap; a body is never read before the
token is checked, and must arrive within ``BODY_TIMEOUT`` (else 408), on
``/app`` too, where at most ``MAX_OPEN_APP_BODIES`` are read at once; an
answer sent before its body was read closes the connection. The server
closes connections that send no request head within ``HEADER_TIMEOUT`` and
keeps few idle ones (``server_limits``).
Handlers never log bodies; the uvicorn access log (on stderr) shows methods
and paths only, with the values of secret query parameters (the app's pairing
``code``, a ``token``) replaced by ``[redacted]`` (``RedactedAccessLog``).
"""

from __future__ import annotations

import asyncio
import hmac
import json
import logging
import re
from collections.abc import Callable, Sequence
from typing import Annotated, Any

from fastapi import Depends, FastAPI, HTTPException, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from fastapi.security import HTTPAuthorizationCredentials, HTTPBearer
from pydantic import BaseModel
from starlette.exceptions import HTTPException as StarletteHTTPException
from starlette.requests import ClientDisconnect
from uvicorn.protocols.http.h11_impl import H11Protocol

from robethichor._errors import InputError, InvalidInputError, RobEthiChorError
from robethichor.ontology import ValidationReport

from ._agent import Agent, DocumentKind, MediaType
from ._schemas import (
    ActiveAnswer,
    ContextView,
    ErrorBody,
    GoalAnswer,
    GoalRequest,
    Health,
    InputErrorBody,
    InvalidBody,
    NegotiationList,
    NegotiationRequest,
    NegotiationView,
    PartyInstalled,
    ProofView,
    PublicHealth,
    RecordsDeleted,
    RoundView,
    ShaclReport,
    UploadAnswer,
)

__all__ = ["DEFAULT_MAX_BODY", "Mount", "RedactedAccessLog", "create_app", "server_limits"]

#: 1 MiB: a scalability status with 300 conditions in Turtle is about 100 KiB.
DEFAULT_MAX_BODY = 1024 * 1024

#: A hook that adds routes to the connector: ``mount(api, agent, guard)``, where
#: ``guard`` is the dependency list that demands the bearer token. The CLI
#: passes RobEthiApp's ``include_app``; the agent layer does not know the app.
Mount = Callable[[FastAPI, Agent, list[Any]], None]


_BEARER = HTTPBearer(auto_error=False, description="the agent's token (see --token-file)")
_Credentials = Annotated[HTTPAuthorizationCredentials | None, Depends(_BEARER)]


class _BodyLimit:
    """ASGI middleware: the token first, then 413 when a body is larger than ``limit`` bytes.

    Nothing is buffered here: a request with a body and without the right
    bearer token is answered 401 before a byte of the body is read (except on
    the app's own ``/app`` pages, which use their paired-session cookie), and
    the size is counted on the bytes the route actually reads, so a chunked
    upload cannot get around the cap either.

    Every body, ``/app`` included, must arrive within ``BODY_TIMEOUT``. An
    answer sent before its request's body was read (the app's "not paired"
    page) closes the connection, so a body trickling in after it holds
    nothing. The middleware cannot check the app's cookie, so at most
    ``MAX_OPEN_APP_BODIES`` ``/app`` bodies are read at once: a newcomer
    cuts the oldest (503), as the idle-connection cap does, so a flood of
    slow bodies costs a bounded number of connections and never locks a
    real client out for long.
    """

    def __init__(self, app: Any, *, limit: int, token: bytes) -> None:
        self.app = app
        self.limit = limit
        self.token = token
        self.open_app_bodies: dict[object, asyncio.Event] = {}  # oldest first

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
        own_auth = path.startswith(_OWN_AUTH_PREFIXES)
        if has_body and not own_auth:
            scheme, _, given = authorization.partition(b" ")
            ok = hmac.compare_digest(given.strip(), self.token)
            if scheme.lower() != b"bearer" or not ok:
                await _plain(send, 401, "missing or wrong bearer token",
                             headers=[(b"www-authenticate", b"Bearer")])
                return
        key = object()
        evicted = self._admit(key) if has_body and own_auth else None
        try:
            await self._serve(scope, receive, send, has_body=has_body, evicted=evicted,
                              read=lambda: self.open_app_bodies.pop(key, None))
        finally:
            self.open_app_bodies.pop(key, None)

    def _admit(self, key: object) -> asyncio.Event:
        """Count one more ``/app`` body being read; cut the oldest beyond the cap."""
        while len(self.open_app_bodies) >= MAX_OPEN_APP_BODIES:
            oldest = next(iter(self.open_app_bodies))
            self.open_app_bodies.pop(oldest).set()
        event = asyncio.Event()
        self.open_app_bodies[key] = event
        return event

    async def _serve(self, scope: dict[str, Any], receive: Any, send: Any, *, has_body: bool,
                     evicted: asyncio.Event | None, read: Callable[[], object]) -> None:
        size = 0
        limit = self.limit
        answered = False
        started = False
        body_read = not has_body
        loop = asyncio.get_running_loop()
        deadline = loop.time() + BODY_TIMEOUT

        async def next_message(left: float) -> dict[str, Any] | str:
            """The next ASGI message, or why none came: "late" or "evicted"."""
            if evicted is None:
                try:
                    return await asyncio.wait_for(receive(), timeout=left)  # type: ignore[no-any-return]
                except TimeoutError:
                    return "late"
            if evicted.is_set():
                return "evicted"
            receiving = asyncio.ensure_future(receive())
            cut = asyncio.ensure_future(evicted.wait())
            done, _ = await asyncio.wait({receiving, cut}, timeout=left,
                                         return_when=asyncio.FIRST_COMPLETED)
            cut.cancel()
            if receiving in done:
                return receiving.result()  # type: ignore[no-any-return]
            receiving.cancel()
            return "evicted" if cut in done else "late"

        async def counted() -> dict[str, Any]:
            nonlocal size, answered, body_read
            if answered:
                return {"type": "http.disconnect"}
            if body_read:
                # No body (left) to bound: a streaming answer (the app's live events)
                # waits here for the client to leave, for as long as it stays.
                return await receive()  # type: ignore[no-any-return]
            message = await next_message(max(deadline - loop.time(), 0.001))
            if message == "late":
                # A body trickled in too slowly: the connection is not worth holding.
                if not started:
                    await _plain(send, 408, f"request body not received within "
                                 f"{BODY_TIMEOUT:.0f} s")
                answered = True
                return {"type": "http.disconnect"}
            if message == "evicted":
                if not started:
                    await _plain(send, 503, "too many request bodies in flight; try again")
                answered = True
                return {"type": "http.disconnect"}
            assert isinstance(message, dict)
            if message.get("type") == "http.request":
                size += len(message.get("body", b""))
                if not message.get("more_body", False):
                    body_read = True
                    read()  # no longer an open body: its slot is free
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
            if message.get("type") == "http.response.start" and not body_read:
                # Answered before the body was read: close, or the rest of the body
                # could trickle in for ever on a kept-alive connection.
                message = {**message, "headers": [*message.get("headers", ()),
                                                  (b"connection", b"close")]}
            started = True
            await send(message)

        try:
            await self.app(scope, counted, guarded)
        except ClientDisconnect:
            # The client hung up mid-body: nobody to answer, and nothing for the
            # operator either (uvicorn would log a traceback per hang-up, which a
            # flood of slow bodies turns into a flood of tracebacks).
            return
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
#: How many ``/app`` request bodies are read at once (see ``_BodyLimit``).
MAX_OPEN_APP_BODIES = 64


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


class _GuardedH11(H11Protocol):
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


#: Query parameters whose values are secrets: the pairing URL's single-use code, a token.
_SECRET_QUERY = re.compile(r"([?&](?:code|token|access_token)=)[^&#\s]*", re.IGNORECASE)


class RedactedAccessLog(logging.Filter):
    """The uvicorn access log without secrets: ``/app/pair?code=[redacted]``.

    A pairing code in the log would let whoever reads the log pair a phone
    with the robot while the code lives. uvicorn logs ``(client, method,
    path with query, HTTP version, status)``; only the path is rewritten.
    """

    def filter(self, record: logging.LogRecord) -> bool:
        args = record.args
        if isinstance(args, tuple) and len(args) >= 3 and isinstance(args[2], str):
            record.args = (*args[:2], _SECRET_QUERY.sub(r"\1[redacted]", args[2]), *args[3:])
        return True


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


def _error_response(error: RobEthiChorError) -> JSONResponse:
    if isinstance(error, InvalidInputError):
        # Every SHACL failure carries its ValidationReport; another rule broken has none.
        report = error.report if isinstance(error.report, ValidationReport) else None
        body: BaseModel = InvalidBody(error=error.message,
                                      report=None if report is None else ShaclReport.of(report))
        return JSONResponse(status_code=422, content=body.model_dump())
    if isinstance(error, InputError):
        body = InputErrorBody(error=error.message, source=error.source, line=error.line,
                              term=error.term)
        # 400, or what the error says (422 for a document naming another one to load)
        return JSONResponse(status_code=getattr(error, "http_status", 400),
                            content=body.model_dump())
    status = getattr(error, "http_status", 503)
    return JSONResponse(status_code=status, content=ErrorBody(error=error.message).model_dump())


#: What the routes answer besides their own model, for the OpenAPI document.
_ERRORS: dict[int | str, dict[str, Any]] = {
    401: {"model": ErrorBody, "description": "missing or wrong bearer token"},
    409: {"model": ErrorBody, "description": "the robot cannot negotiate yet"},
}
_UPLOAD_ERRORS: dict[int | str, dict[str, Any]] = {
    **_ERRORS,
    400: {"model": InputErrorBody, "description": "the document cannot be read"},
    413: {"model": ErrorBody, "description": "the body is larger than --max-body"},
    415: {"model": ErrorBody, "description": "not text/turtle, application/ld+json or "
          "application/json"},
    422: {"model": InvalidBody, "description": "the document does not conform (the SHACL "
          "report); nothing changed"},
}


async def _body(request: Request) -> bytes:
    """The request body, read on the event loop (the route itself runs in the threadpool)."""
    return await request.body()


_Body = Annotated[bytes, Depends(_body)]
_Media = Annotated[MediaType, Depends(_media_type)]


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

    @api.exception_handler(StarletteHTTPException)
    async def _http_error(_: Request, error: StarletteHTTPException) -> JSONResponse:
        # The same body as every other error (``ErrorBody``); "detail" stays for FastAPI clients.
        text = str(error.detail)
        return JSONResponse(status_code=error.status_code, headers=error.headers,
                            content=ErrorBody(error=text, detail=text).model_dump())

    @api.exception_handler(RequestValidationError)
    async def _invalid_request(_: Request, error: RequestValidationError) -> JSONResponse:
        # FastAPI's own answer echoes each "input", and fails (500) on a NaN it cannot
        # write as JSON: answer the place and the reason only.
        detail = [{"loc": list(e.get("loc", ())), "msg": str(e.get("msg", "")),
                   "type": str(e.get("type", ""))} for e in error.errors()]
        text = "; ".join(f"{'.'.join(str(p) for p in d['loc'])}: {d['msg']}" for d in detail)
        return JSONResponse(status_code=422, content={"error": text, "detail": detail})

    def _upload(kind: DocumentKind, media: MediaType, body: bytes) -> dict[str, Any]:
        if not body.strip():
            raise HTTPException(status_code=400, detail=f"empty {kind} document")
        return agent.upload(kind, body, media)

    # Plain ``def`` routes: FastAPI runs them in its threadpool, where loading, SHACL
    # validation and negotiating may block; only reading the body (``_body``) is async.

    @api.put("/profile", dependencies=guard, summary="Upload the user's ethical profile",
             response_model=UploadAnswer, responses=_UPLOAD_ERRORS)
    def put_profile(media: _Media, body: _Body) -> dict[str, Any]:
        return _upload(DocumentKind.PROFILE, media, body)

    @api.put("/status", dependencies=guard, summary="Upload the user's current status",
             response_model=UploadAnswer, responses=_UPLOAD_ERRORS)
    def put_status(media: _Media, body: _Body) -> dict[str, Any]:
        return _upload(DocumentKind.STATUS, media, body)

    @api.put("/context", dependencies=guard, summary="Declare the robot's context",
             response_model=UploadAnswer, responses=_UPLOAD_ERRORS)
    def put_context(media: _Media, body: _Body) -> dict[str, Any]:
        return _upload(DocumentKind.CONTEXT, media, body)

    @api.post("/observations", dependencies=guard, summary="Report observations of the context",
              response_model=UploadAnswer, responses=_UPLOAD_ERRORS)
    def post_observations(media: _Media, body: _Body) -> dict[str, Any]:
        return _upload(DocumentKind.OBSERVATIONS, media, body)

    @api.post("/goal", dependencies=guard, summary="Select the robot's goal",
              response_model=GoalAnswer, responses=_ERRORS)
    def post_goal(goal: GoalRequest) -> dict[str, Any]:
        return agent.set_goal(goal.goal, goal.parameters)

    @api.post("/negotiations", dependencies=guard, summary="Negotiate a contended resource "
              "with a peer, or join a resource's round",
              response_model=NegotiationView | RoundView,
              responses={**_ERRORS,
                         400: {"model": InputErrorBody, "description": "a bad peer, task or "
                               "strategy"},
                         504: {"model": NegotiationView, "description": "the peer never "
                               "answered: the record, with \"reason\": \"peer-unreachable\" "
                               "(the robot waits)"}})
    def post_negotiation(request: NegotiationRequest) -> Any:
        fields = request.model_dump()
        task = fields.pop("task")
        if task is not None:  # {"resource": ..., "task": ...}: one task
            fields["tasks"] = [*(fields["tasks"] or []), task]
        record = agent.negotiate(**fields)
        if record.get("reason") == "peer-unreachable":  # no negotiation took place
            return JSONResponse(status_code=504,
                                content=NegotiationView.model_validate(record).model_dump())
        if record.get("kind") == "round" and record.get("state") == "left":
            # no order in time (the resource is down or unreachable): the robot waits
            return JSONResponse(status_code=504,
                                content=RoundView.model_validate(record).model_dump())
        return record

    @api.post("/resources/{name}/release", dependencies=guard,
              summary="Stop using a resource and hand it on (or leave its round)",
              response_model=RoundView,
              responses={**_ERRORS, 400: {"model": InputErrorBody,
                                          "description": "the robot is in no round there"}})
    def release_resource(name: str) -> dict[str, Any]:
        return agent.release(name)

    @api.get("/negotiations", dependencies=guard, summary="Stored negotiations and drop counters",
             response_model=NegotiationList, responses=_ERRORS)
    def list_negotiations() -> dict[str, Any]:
        return agent.negotiations()

    @api.get("/negotiations/{negotiation_id}", dependencies=guard,
             summary="One negotiation: outcome, redacted transcript, explanation; or one "
             "round at a resource",
             response_model=NegotiationView | RoundView,
             responses={**_ERRORS, 404: {"model": ErrorBody, "description": "no such id"}})
    def get_negotiation(negotiation_id: str) -> dict[str, Any]:
        found = agent.negotiation(negotiation_id)
        if found is None:
            raise HTTPException(status_code=404, detail=f"no negotiation {negotiation_id!r}")
        return found

    @api.get("/negotiations/{negotiation_id}/proof", dependencies=guard,
             summary="The outcome statement both robots signed (or why there is none yet)",
             response_model=ProofView, response_model_exclude_none=True,
             responses={**_ERRORS, 404: {"model": ErrorBody, "description": "no such id"}})
    def get_proof(negotiation_id: str) -> dict[str, Any]:
        found = agent.proof(negotiation_id)
        if found is None:
            raise HTTPException(status_code=404, detail=f"no negotiation {negotiation_id!r}")
        return found

    @api.delete("/negotiations", dependencies=guard,
                summary="Delete every negotiation record, in the records file too",
                response_model=RecordsDeleted, responses=_ERRORS)
    def delete_negotiations() -> dict[str, Any]:
        return agent.forget_negotiations()

    @api.get("/context", dependencies=guard, summary="The inferred context",
             response_model=ContextView, responses=_ERRORS)
    def get_context() -> dict[str, Any]:
        return agent.context_json()

    @api.get("/profile/active", dependencies=guard, summary="The active context profile",
             response_model=ActiveAnswer, responses=_ERRORS)
    def get_active() -> dict[str, Any]:
        return agent.active_json()

    @api.get("/health", summary="Liveness; with the token also readiness, peers and drop "
             "counters", response_model=Health | PublicHealth)
    def get_health(credentials: _Credentials) -> dict[str, Any]:
        # Without the token: alive, nothing else (no peer names, no counters).
        given = b"" if credentials is None else credentials.credentials.encode()
        if credentials is None or not hmac.compare_digest(given, expected):
            return {"status": "ok"}
        return agent.health()

    if agent.experiments:

        @api.put("/party", dependencies=guard,
                 summary="Experiments only: install a precomputed party",
                 response_model=PartyInstalled, responses=_UPLOAD_ERRORS)
        def put_party(media: _Media, body: _Body) -> dict[str, Any]:
            if media is not MediaType.JSON:
                raise HTTPException(status_code=415, detail="a party is application/json")
            return agent.set_party_json(body)

    for mount in mounts:  # e.g. RobEthiApp on the same origin: /app and GET /pairing
        mount(api, agent, guard)

    return _BodyLimit(api, limit=max_body, token=expected)
