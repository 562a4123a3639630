"""The connector's routes, as FastAPI routers over the ``Agent`` (see ``_connector``).

Each route is a plain function on an ``APIRouter``: the agent and the token
come in through dependencies (``AgentDep``, ``require_token``), read from the
application's state, where ``create_app`` puts them; every route returns its
answer's model (``_schemas``), so the OpenAPI document describes each answer
and FastAPI checks it. ``create_app`` includes ``guarded`` (behind the bearer
token), ``public`` (``GET /health``) and, with ``--experiments``,
``experiments``.

Plain ``def`` routes: FastAPI runs them in its threadpool, where loading,
SHACL validation and negotiating may block; only reading the body (``_body``)
is async.
"""

from __future__ import annotations

import hmac
from typing import Annotated, Any

from fastapi import APIRouter, Depends, FastAPI, HTTPException, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from fastapi.security import HTTPAuthorizationCredentials, HTTPBearer
from pydantic import BaseModel, TypeAdapter
from starlette.exceptions import HTTPException as StarletteHTTPException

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

__all__ = [
    "AgentDep", "experiments", "guarded", "install_error_handlers", "public", "require_token",
]

_BEARER = HTTPBearer(auto_error=False, description="the agent's token (see --token-file)")
_Credentials = Annotated[HTTPAuthorizationCredentials | None, Depends(_BEARER)]


def _agent(request: Request) -> Agent:
    """The connector's agent (``create_app`` keeps it in the application's state)."""
    agent: Agent = request.app.state.agent
    return agent


AgentDep = Annotated[Agent, Depends(_agent)]


def _token_given(request: Request, credentials: HTTPAuthorizationCredentials | None) -> bool:
    expected: bytes = request.app.state.token
    given = b"" if credentials is None else credentials.credentials.encode()
    # Compare in constant time; a missing token is compared too (no early exit).
    ok = hmac.compare_digest(given, expected)
    return credentials is not None and credentials.scheme.lower() == "bearer" and ok


def require_token(request: Request, credentials: _Credentials) -> None:
    """The dependency of every guarded route: 401 without the agent's bearer token."""
    if not _token_given(request, credentials):
        raise HTTPException(status_code=401, detail="missing or wrong bearer token",
                            headers={"WWW-Authenticate": "Bearer"})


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


async def _body(request: Request) -> bytes:
    """The request body, read on the event loop (the route itself runs in the threadpool)."""
    return await request.body()


_Body = Annotated[bytes, Depends(_body)]
_Media = Annotated[MediaType, Depends(_media_type)]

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
_NOT_FOUND: dict[int | str, dict[str, Any]] = {
    **_ERRORS, 404: {"model": ErrorBody, "description": "no such id"}}

#: A negotiation's record or a round's, as ``GET /negotiations/{id}`` answers either.
_Record = NegotiationView | RoundView
_RECORD: TypeAdapter[_Record] = TypeAdapter(_Record)

guarded = APIRouter(dependencies=[Depends(require_token)])
public = APIRouter()
experiments = APIRouter(dependencies=[Depends(require_token)])


def _upload(agent: Agent, kind: DocumentKind, media: MediaType, body: bytes) -> UploadAnswer:
    if not body.strip():
        raise HTTPException(status_code=400, detail=f"empty {kind} document")
    return UploadAnswer.model_validate(agent.upload(kind, body, media))


@guarded.put("/profile", summary="Upload the user's ethical profile", responses=_UPLOAD_ERRORS)
def put_profile(agent: AgentDep, media: _Media, body: _Body) -> UploadAnswer:
    return _upload(agent, DocumentKind.PROFILE, media, body)


@guarded.put("/status", summary="Upload the user's current status", responses=_UPLOAD_ERRORS)
def put_status(agent: AgentDep, media: _Media, body: _Body) -> UploadAnswer:
    return _upload(agent, DocumentKind.STATUS, media, body)


@guarded.put("/context", summary="Declare the robot's context", responses=_UPLOAD_ERRORS)
def put_context(agent: AgentDep, media: _Media, body: _Body) -> UploadAnswer:
    return _upload(agent, DocumentKind.CONTEXT, media, body)


@guarded.post("/observations", summary="Report observations of the context",
              responses=_UPLOAD_ERRORS)
def post_observations(agent: AgentDep, media: _Media, body: _Body) -> UploadAnswer:
    return _upload(agent, DocumentKind.OBSERVATIONS, media, body)


@guarded.post("/goal", summary="Select the robot's goal", responses=_ERRORS)
def post_goal(agent: AgentDep, goal: GoalRequest) -> GoalAnswer:
    return GoalAnswer.model_validate(agent.set_goal(goal.goal, goal.parameters))


@guarded.post("/negotiations", summary="Negotiate a contended resource with a peer, or join "
              "a resource's round", response_model=_Record,
              responses={**_ERRORS,
                         400: {"model": InputErrorBody, "description": "a bad peer, task or "
                               "strategy"},
                         504: {"model": NegotiationView, "description": "the peer never "
                               "answered: the record, with \"reason\": \"peer-unreachable\" "
                               "(the robot waits)"}})
def post_negotiation(agent: AgentDep, request: NegotiationRequest) -> _Record | JSONResponse:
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
        return JSONResponse(status_code=504, content=RoundView.model_validate(record).model_dump())
    return _RECORD.validate_python(record)


@guarded.post("/resources/{name}/release",
              summary="Stop using a resource and hand it on (or leave its round)",
              responses={**_ERRORS, 400: {"model": InputErrorBody,
                                          "description": "the robot is in no round there"}})
def release_resource(agent: AgentDep, name: str) -> RoundView:
    return RoundView.model_validate(agent.release(name))


@guarded.get("/negotiations", summary="Stored negotiations and drop counters",
             responses=_ERRORS)
def list_negotiations(agent: AgentDep) -> NegotiationList:
    return NegotiationList.model_validate(agent.negotiations())


@guarded.get("/negotiations/{negotiation_id}",
             summary="One negotiation: outcome, redacted transcript, explanation; or one "
             "round at a resource", response_model=_Record, responses=_NOT_FOUND)
def get_negotiation(agent: AgentDep, negotiation_id: str) -> _Record:
    found = agent.negotiation(negotiation_id)
    if found is None:
        raise HTTPException(status_code=404, detail=f"no negotiation {negotiation_id!r}")
    return _RECORD.validate_python(found)


@guarded.get("/negotiations/{negotiation_id}/proof",
             summary="The outcome statement both robots signed (or why there is none yet)",
             response_model_exclude_none=True, responses=_NOT_FOUND)
def get_proof(agent: AgentDep, negotiation_id: str) -> ProofView:
    found = agent.proof(negotiation_id)
    if found is None:
        raise HTTPException(status_code=404, detail=f"no negotiation {negotiation_id!r}")
    return ProofView.model_validate(found)


@guarded.delete("/negotiations", summary="Delete every negotiation record, in the records "
                "file too", responses=_ERRORS)
def delete_negotiations(agent: AgentDep) -> RecordsDeleted:
    return RecordsDeleted.model_validate(agent.forget_negotiations())


@guarded.get("/context", summary="The inferred context", responses=_ERRORS)
def get_context(agent: AgentDep) -> ContextView:
    return ContextView.model_validate(agent.context_json())


@guarded.get("/profile/active", summary="The active context profile", responses=_ERRORS)
def get_active(agent: AgentDep) -> ActiveAnswer:
    return ActiveAnswer.model_validate(agent.active_json())


@guarded.get("/openapi.json", include_in_schema=False)
async def openapi_document(request: Request) -> dict[str, Any]:  # Any: OpenAPI's JSON
    document: dict[str, Any] = request.app.openapi()  # Any: OpenAPI's JSON
    return document


@public.get("/health", summary="Liveness; with the token also readiness, peers and drop "
            "counters", response_model=Health | PublicHealth)
def get_health(agent: AgentDep, request: Request,
               credentials: _Credentials) -> Health | PublicHealth:
    # Without the token: alive, nothing else (no peer names, no counters).
    if not _token_given(request, credentials):
        return PublicHealth(status="ok")
    return Health.model_validate(agent.health())


@experiments.put("/party", summary="Experiments only: install a precomputed party",
                 responses=_UPLOAD_ERRORS)
def put_party(agent: AgentDep, media: _Media, body: _Body) -> PartyInstalled:
    if media is not MediaType.JSON:
        raise HTTPException(status_code=415, detail="a party is application/json")
    return PartyInstalled.model_validate(agent.set_party_json(body))


# -- errors: one body for every error ---------------------------------------------------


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


async def _robethichor_error(_: Request, error: RobEthiChorError) -> JSONResponse:
    return _error_response(error)


async def _http_error(_: Request, error: StarletteHTTPException) -> JSONResponse:
    # The same body as every other error (``ErrorBody``); "detail" stays for FastAPI clients.
    text = str(error.detail)
    return JSONResponse(status_code=error.status_code, headers=error.headers,
                        content=ErrorBody(error=text, detail=text).model_dump())


async def _invalid_request(_: Request, error: RequestValidationError) -> JSONResponse:
    # FastAPI's own answer echoes each "input", and fails (500) on a NaN it cannot
    # write as JSON: answer the place and the reason only.
    detail = [{"loc": list(e.get("loc", ())), "msg": str(e.get("msg", "")),
               "type": str(e.get("type", ""))} for e in error.errors()]
    text = "; ".join(f"{'.'.join(str(p) for p in d['loc'])}: {d['msg']}" for d in detail)
    return JSONResponse(status_code=422, content={"error": text, "detail": detail})


def install_error_handlers(api: FastAPI) -> None:
    """One body for every error the connector answers (``ErrorBody`` and its kinds)."""
    api.exception_handler(RobEthiChorError)(_robethichor_error)
    api.exception_handler(StarletteHTTPException)(_http_error)
    api.exception_handler(RequestValidationError)(_invalid_request)
