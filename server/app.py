"""The app factory: ``create_app(settings)`` builds storage, jobs, routes and the web client.

Nothing is created at import time; each call makes its own engine, so tests run many apps
side by side.
"""

from __future__ import annotations

import gc
import logging
import os
from collections.abc import AsyncIterator
from contextlib import asynccontextmanager
from pathlib import Path

from fastapi import FastAPI
from fastapi.staticfiles import StaticFiles
from starlette.types import ASGIApp, Message, Receive, Scope, Send

from opticalflow.store import TILES
from server.api.deps import AppState
from server.api.docs import install_docs
from server.api.routes import ROUTERS
from server.auth import Passwords
from server.config import Settings
from server.db.engine import Database
from server.errors import install_error_handlers
from server.jobs.worker import Workers
from server.media import MediaStore, open_media

log = logging.getLogger(__name__)

WEB_DIR = Path(__file__).resolve().parent.parent / "web"
JSON_BODY_LIMIT = 32 * 2**20
SECURITY_HEADERS = [
    (b"x-content-type-options", b"nosniff"),
    (b"referrer-policy", b"no-referrer"),
    (b"x-frame-options", b"DENY"),
    (
        b"content-security-policy",
        b"default-src 'self'; img-src 'self' blob: data:; style-src 'self'; "
        b"script-src 'self'; object-src 'none'; frame-ancestors 'none'",
    ),
]


def open_storage(settings: Settings) -> tuple[Database, MediaStore]:
    """The migrated database and the media store that ``settings`` name (checked: a bucket
    that cannot be reached is a ValueError that says so), its scratch swept of what killed
    processes left there (``MediaStore.sweep_scratch``)."""
    settings.data_dir.mkdir(parents=True, exist_ok=True)
    media = open_media(settings)
    media.check()
    if swept := media.sweep_scratch():
        log.info("removed %d leftovers of killed processes from %s", swept, media.scratch)
    db = Database(settings.sqlalchemy_url)
    db.migrate()
    return db, media


def create_app(settings: Settings, *, run_workers: bool = True) -> FastAPI:
    """The app; its job system dispatches jobs and, with ``run_workers``, runs them too (in
    the one process of the data folder holding ``jobs.lock``: ``server.jobs.worker``)."""
    db, media = open_storage(settings)
    TILES.max_bytes = settings.flow_tile_cache_mb * 2**20
    passwords = Passwords(settings.argon2_time_cost, settings.argon2_memory_kib)
    workers = Workers(db, media, settings, consume=run_workers, exclusive=True)
    state = AppState(settings=settings, db=db, media=media, passwords=passwords, workers=workers)

    @asynccontextmanager
    async def lifespan(_: FastAPI) -> AsyncIterator[None]:
        # The loaded libraries' objects never become garbage; frozen, they are left out of
        # every collection. Otherwise each full collection walks them all and stalls every
        # request in flight (the p99 of benchmarks/api_load.py; docs/benchmarks.md).
        gc.collect()
        gc.freeze()
        workers.start()
        try:
            yield
        finally:
            workers.stop()
            db.dispose()

    # /docs is Swagger UI from local files (server/api/docs.py); FastAPI's pages load theirs
    # from CDNs, which the CSP blocks.
    app = FastAPI(
        title="tapvid-annotator",
        version="0.1.0",
        lifespan=lifespan,
        docs_url=None,
        redoc_url=None,
    )
    app.state.tapvid = state
    install_error_handlers(app)
    for router, errors in ROUTERS:
        app.include_router(router, prefix="/api", responses=errors)
    install_docs(app)
    if (WEB_DIR / "index.html").exists():
        app.mount("/", StaticFiles(directory=WEB_DIR, html=True), name="web")
    app.add_middleware(BodyLimitAndHeaders, upload_limit=settings.max_upload_mb * 2**20)
    return app


SERVE_NO_WORKERS = "TAPVID_SERVE_NO_WORKERS"  # set by ``serve --no-workers`` for its processes


def app_from_env() -> FastAPI:
    """``create_app`` with settings from the environment: the factory that each of
    ``tapvid-annotator serve --processes N`` processes calls."""
    return create_app(Settings.from_env(), run_workers=os.environ.get(SERVE_NO_WORKERS) != "1")


class BodyLimitAndHeaders:
    """Refuse bodies over the limit before reading them (413); add security headers.

    Uploads (``POST .../videos`` and ``POST .../imports``) may be as large as the upload limit
    plus multipart framing; every other body is limited to 32 MiB.
    """

    def __init__(self, app: ASGIApp, upload_limit: int) -> None:
        self.app = app
        self.upload_limit = upload_limit

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        is_upload = scope["method"] == "POST" and scope["path"].endswith(("/videos", "/imports"))
        limit = self.upload_limit + 2**20 if is_upload else JSON_BODY_LIMIT
        declared = dict(scope["headers"]).get(b"content-length")
        if declared is not None and declared.isdigit() and int(declared) > limit:
            await _too_large(send, limit)
            return
        received = 0
        too_large = False

        async def limited_receive() -> Message:
            nonlocal received, too_large
            message = await receive()
            if message["type"] == "http.request":
                received += len(message.get("body", b""))
                if received > limit:  # stop reading; whatever the app answers becomes a 413
                    too_large = True
                    raise _BodyTooLarge
            return message

        answered = False

        async def send_or_refuse(message: Message) -> None:
            nonlocal answered
            if too_large:
                if not answered:
                    answered = True
                    await _too_large(send, limit)
                return
            if message["type"] == "http.response.start":
                message["headers"] = list(message.get("headers", [])) + SECURITY_HEADERS
            await send(message)

        try:
            await self.app(scope, limited_receive, send_or_refuse)
        except _BodyTooLarge:
            await send_or_refuse({"type": "http.response.start"})


class _BodyTooLarge(Exception):
    """Raised into the app when a body passes the limit, so no handler sees a partial body."""


async def _too_large(send: Send, limit: int) -> None:
    body = b'{"detail": "request body is larger than the limit of %d MiB"}' % (limit // 2**20)
    await send(
        {
            "type": "http.response.start",
            "status": 413,
            "headers": [(b"content-type", b"application/json")] + SECURITY_HEADERS,
        }
    )
    await send({"type": "http.response.body", "body": body})
