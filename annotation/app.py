"""The annotation app: the page (plain HTML/JS/CSS from this package) and its JSON API.

API (docs/annotation.md): ``GET /api/scenes``, ``GET /api/scenes/{position}/image``,
``GET /api/scenes/{position}/model/{type}`` (``--show-model`` only), ``GET /api/annotations?annotator=NAME``,
``POST /api/annotations`` (one DESIGN §7 line; answers with the saved line), ``POST /api/brush``
(strokes → polygons), ``GET /api/status``. Every error is a 4xx/5xx with ``{"error": one sentence}``.
"""
from __future__ import annotations

import json
import logging
import secrets
from importlib import resources

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse, Response
from starlette.concurrency import run_in_threadpool
from starlette.exceptions import HTTPException as StarletteHTTPException

from annotation.regions import RegionError, brush_polygons, check_polygons
from annotation.scenes import SceneSet
from annotation.status import set_status
from annotation.store import AnnotationStore
from evaluation.annotations import annotation_row, parse_annotation
from warehouse.errors import UserError
from warehouse.text import unsafe_character

MAX_BODY_BYTES = 1 << 20          # one scene's line or brush strokes; far above what a person draws
MAX_NAME = 100
MAX_DEPTH = 16                    # levels of nesting a body may have (an annotation line has 4)
TOKEN_COOKIE = "homerisk_token"
# no inline script or style, no plug-ins, nothing from elsewhere: data that slipped into the page as HTML cannot run
CONTENT_SECURITY_POLICY = ("default-src 'self'; script-src 'self'; style-src 'self'; img-src 'self' data: blob:; "
                           "object-src 'none'; base-uri 'none'; form-action 'self'; frame-ancestors 'none'")
STATIC = {"app.js": "text/javascript", "app.css": "text/css"}
log = logging.getLogger("homerisk.annotate")


class ApiError(Exception):
    """A request the app refuses: HTTP ``status`` and one sentence."""

    def __init__(self, status: int, message: str):
        super().__init__(message)
        self.status, self.message = status, message


def _error(status: int, message: str) -> JSONResponse:
    return JSONResponse({"error": message}, status_code=status)


def _host_name(header: str) -> str:
    """``127.0.0.1:8000`` → ``127.0.0.1``, ``[::1]:8000`` → ``[::1]``."""
    if header.startswith("["):
        return header.split("]", 1)[0] + "]"
    return header.rsplit(":", 1)[0] if header.count(":") == 1 else header


def _static(name: str) -> bytes:
    return resources.files("annotation").joinpath("static", name).read_bytes()


async def _json_body(request: Request, limit: int):
    """The request's JSON body, refused when it is not JSON or larger than ``limit`` bytes."""
    if request.headers.get("content-type", "").split(";")[0].strip().lower() != "application/json":
        raise ApiError(415, "The body must be JSON, sent with Content-Type: application/json.")
    declared = request.headers.get("content-length")
    if declared is not None and (not declared.isdigit() or int(declared) > limit):
        raise ApiError(413, f"The body is larger than the limit of {limit} bytes.")
    body = bytearray()
    async for chunk in request.stream():
        body += chunk
        if len(body) > limit:
            raise ApiError(413, f"The body is larger than the limit of {limit} bytes.")
    nested = f"The body is nested deeper than the limit of {MAX_DEPTH} levels of arrays and objects."
    try:
        value = json.loads(body.decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError):
        raise ApiError(400, "The body is not valid UTF-8 JSON.") from None
    except RecursionError:                   # Python's own limit, ~1,000 levels, met while parsing
        raise ApiError(400, nested) from None
    if _depth(value) > MAX_DEPTH:
        raise ApiError(400, nested)
    return value


def _depth(value) -> int:
    """How deeply arrays and objects nest in ``value`` (a scalar: 0), without recursion."""
    deepest, todo = 0, [(value, 1)]
    while todo:
        item, level = todo.pop()
        children = item.values() if isinstance(item, dict) else item if isinstance(item, list) else None
        if children is not None:
            deepest = max(deepest, level)
            if level <= MAX_DEPTH:               # deeper than the limit is already refused
                todo.extend((c, level + 1) for c in children)
    return deepest


def create_app(scenes: SceneSet, store: AnnotationStore, *, set_name: str, token: str | None = None,
               show_model: bool = False, allowed_hosts: tuple[str, ...] | None = None,
               max_body: int = MAX_BODY_BYTES) -> FastAPI:
    """The app for one set. ``token``: required on every request (header ``Authorization: Bearer``,
    ``?token=`` or the cookie the page gets); ``allowed_hosts``: refuse other ``Host`` headers
    (against DNS rebinding of a loopback server); ``show_model``: serve the run's maps."""
    app = FastAPI(title="homerisk annotate", docs_url=None, redoc_url=None, openapi_url=None)
    types = list(scenes.types)
    model = show_model and scenes.run_dir is not None

    @app.middleware("http")
    async def guard(request: Request, call_next):
        if allowed_hosts is not None:
            host = _host_name(request.headers.get("host", ""))
            if host not in allowed_hosts:
                return _error(400, f"Host {host!r} is not this server's address.")
        if token is not None:
            given = request.headers.get("authorization", "")
            given = given[7:] if given.lower().startswith("bearer ") else None
            given = given or request.query_params.get("token") or request.cookies.get(TOKEN_COOKIE) or ""
            if not secrets.compare_digest(given.encode(), token.encode()):
                return _error(401, "This server needs its token: open the URL it printed, or send Authorization: Bearer TOKEN.")
        try:
            response = await call_next(request)
        except Exception:  # never a stack trace to the client; the server's log has it
            log.exception("request %s %s failed", request.method, request.url.path)
            return _error(500, "The server failed on this request; its log says why.")
        if token is not None and request.query_params.get("token") == token:
            response.set_cookie(TOKEN_COOKIE, token, httponly=True, samesite="strict")
        response.headers.setdefault("Cache-Control", "no-store")
        response.headers.setdefault("X-Content-Type-Options", "nosniff")
        response.headers.setdefault("Content-Security-Policy", CONTENT_SECURITY_POLICY)
        return response

    @app.exception_handler(ApiError)
    async def api_error(request, err: ApiError):
        return _error(err.status, err.message)

    @app.exception_handler(UserError)
    async def user_error(request, err: UserError):
        return _error(400, str(err))

    @app.exception_handler(StarletteHTTPException)
    async def http_error(request, err: StarletteHTTPException):
        message = {404: f"There is nothing at {request.url.path}.",
                   405: f"{request.method} is not allowed on {request.url.path}."}.get(err.status_code, str(err.detail))
        return _error(err.status_code, message)

    @app.exception_handler(RequestValidationError)
    async def invalid(request, err: RequestValidationError):
        first = err.errors()[0] if err.errors() else {}
        where = ".".join(str(p) for p in first.get("loc", ()) if p not in ("query", "path", "body")) or "the request"
        return _error(422, f"{where}: {first.get('msg', 'invalid value')}.")

    def scene_at(position: int):
        if not 0 <= position < len(scenes):
            raise ApiError(404, f"There is no scene at position {position}; the set has {len(scenes)}.")
        return scenes.scenes[position]

    @app.get("/")
    async def page():
        return Response(_static("index.html"), media_type="text/html; charset=utf-8")

    @app.get("/static/{name}")
    async def static(name: str):
        if name not in STATIC:           # looked up, never joined into a path
            raise ApiError(404, f"There is no static file {name!r}.")
        return Response(_static(name), media_type=STATIC[name])

    @app.get("/api/scenes")
    async def list_scenes():
        return {"set": set_name, "types": types, "show_model": model, "scenes": [
            {"scene_id": s.scene_id, "position": i, "width": s.width, "height": s.height, "has_rgb": s.has_rgb,
             "image": f"/api/scenes/{i}/image",
             **({"model": {t: f"/api/scenes/{i}/model/{t}" for t in types}} if model else {})}
            for i, s in enumerate(scenes.scenes)]}

    @app.get("/api/scenes/{position}/image")
    async def image(position: int):
        return Response(scene_at(position).jpeg, media_type="image/jpeg")

    @app.get("/api/scenes/{position}/model/{kind}")
    async def model_map(position: int, kind: str):
        scene_at(position)
        if not model:
            raise ApiError(403, "The model's maps are hidden in this session; start it with --show-model --run RUN.")
        if kind not in types:
            raise ApiError(404, f"Accident type {kind!r} is not one of {', '.join(types)}.")
        png = scenes.model_overlay(position, kind)
        if png is None:
            raise ApiError(404, f"The run has no {kind} map for scene {scenes.scenes[position].scene_id}.")
        return Response(png, media_type="image/png")

    def _name(value) -> str:
        if not isinstance(value, str) or not value.strip():
            raise ApiError(422, "annotator must be a non-empty name.")
        value = value.strip()
        bad = unsafe_character(value)
        if bad:
            raise ApiError(400, f"annotator must not contain control or bidirectional-override characters ({bad}).")
        if len(value) > MAX_NAME:
            raise ApiError(422, f"annotator must be at most {MAX_NAME} printable characters.")
        return value

    def _resume(rows: list[dict]) -> int:
        done = {r["scene_id"] for r in rows}
        todo = [i for i, s in enumerate(scenes.scenes) if s.scene_id not in done]
        return todo[0] if todo else max(len(scenes) - 1, 0)

    @app.get("/api/annotations")
    async def annotations(annotator: str | None = None):
        if annotator is None:
            return {"annotations": await run_in_threadpool(store.rows)}
        name = _name(annotator)
        rows = await run_in_threadpool(store.rows, name)
        return {"annotator": name, "annotations": rows, "done": len(rows), "scenes": len(scenes),
                "resume": _resume(rows)}

    @app.post("/api/annotations")
    async def save(request: Request):
        row = await _json_body(request, max_body)
        if not isinstance(row, dict):
            raise ApiError(422, "The body must be one JSON object (a DESIGN §7 line).")
        extra = sorted(set(row) - {"scene_id", "annotator", "risk", "type", "regions"})
        if extra:
            raise ApiError(422, f"Unknown field(s) {', '.join(extra)} in the annotation.")
        position = scenes.position(row.get("scene_id"))
        if position is None:
            raise ApiError(404, "scene_id is not a scene of this set.")
        name = _name(row.get("annotator"))
        scene = scenes.scenes[position]
        try:
            regions = check_polygons(row.get("regions", []), scene.width, scene.height)
        except RegionError as err:
            raise ApiError(422, str(err)) from None
        try:
            checked = parse_annotation({**row, "annotator": name, "regions": regions}, types, where="The annotation")
        except UserError as err:
            raise ApiError(422, str(err)) from None
        saved = await run_in_threadpool(store.save, annotation_row(checked))   # the lock may wait
        log.info("saved %s / %s", scene.scene_id, name)
        return saved

    @app.post("/api/brush")
    async def brush(request: Request):
        body = await _json_body(request, max_body)
        if not isinstance(body, dict):
            raise ApiError(422, "The body must be a JSON object with scene_id, radius and strokes.")
        position = scenes.position(body.get("scene_id"))
        if position is None:
            raise ApiError(404, "scene_id is not a scene of this set.")
        scene = scenes.scenes[position]
        try:
            return {"regions": brush_polygons(body.get("strokes"), body.get("radius"), scene.width, scene.height)}
        except RegionError as err:
            raise ApiError(422, str(err)) from None

    @app.get("/api/status")
    async def status():
        return await run_in_threadpool(set_status, store, set_name)

    return app
