"""Pairing a browser, unpairing it, and its language: the routes of a session itself.

``/app/pair`` is the one page open without a session: it redeems the
single-use code of the pairing URL (``_pairing``) and sets the session
cookie, HttpOnly and SameSite=Strict, scoped to ``/app``.
"""

from __future__ import annotations

from fastapi import APIRouter, Request
from fastapi.responses import HTMLResponse, RedirectResponse, Response

from ._catalog import LANGUAGES, choose_language
from ._kit import KitDep, PostedDep

__all__ = ["router"]

router = APIRouter()


@router.get("/pair")
def pair_page(request: Request, kit: KitDep, code: str = "") -> HTMLResponse:
    """The pairing page of a code: a button to pair, or why the code is refused."""
    valid = bool(code) and kit.store.code_is_valid(code)
    return kit.render(request, "pair.html", None, status=200 if valid else 400,
                      code=code if valid else "", refused=not valid)


@router.post("/pair")
async def pair(request: Request, kit: KitDep) -> Response:
    """Redeem the code: a new session, its cookie, and the home screen."""
    form = await request.form()
    code = form.get("code")
    opened = kit.store.redeem(code) if isinstance(code, str) and code else None
    if opened is None:
        return kit.render(request, "pair.html", None, status=400, code="", refused=True)
    sid, found = opened
    found.lang = choose_language(None, request.headers.get("accept-language"))
    response = RedirectResponse("/app/", status_code=303)
    response.set_cookie(kit.cookie, sid, httponly=True, samesite="strict", path="/app",
                        secure=request.url.scheme == "https",
                        max_age=int(kit.store.session_ttl))
    return response


@router.post("/unpair")
async def unpair(user: PostedDep) -> Response:
    """End this browser's session (the others stay paired)."""
    kit = user.kit
    kit.store.end(user.sid)
    response = kit.render(user.request, "unpaired.html", None, message="pair.unpaired",
                          lang=user.lang)
    response.delete_cookie(kit.cookie, path="/app")
    return response


@router.post("/lang")
async def set_lang(user: PostedDep) -> Response:
    """Switch the session's language, then back to the page it was chosen on."""
    chosen = user.form.get("lang")
    if chosen in LANGUAGES:
        user.session.lang = str(chosen)
    back = user.form.get("back")
    target = back if isinstance(back, str) and back.startswith("/app/") else "/app/"
    return RedirectResponse(target, status_code=303)
