"""The one error shape of the API, ``{"detail": "<for a person>"}``, produced in one place.

Services raise :class:`AppError` subclasses; ``install_error_handlers`` turns them, and
FastAPI's own validation errors, into that shape with the right 4xx status.
``error_responses`` documents that shape in the OpenAPI document (``ErrorOut``), in place of
FastAPI's default 422 schema, which is not what the API sends.
"""

from __future__ import annotations

from typing import Any

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from pydantic import BaseModel
from starlette.exceptions import HTTPException as StarletteHTTPException


class AppError(Exception):
    """An error a client caused; ``status`` is its HTTP status."""

    status = 400

    def __init__(self, detail: str, *, headers: dict[str, str] | None = None) -> None:
        super().__init__(detail)
        self.detail = detail
        self.headers = headers


class BadRequest(AppError):
    status = 400


class Unauthorized(AppError):
    status = 401


class Forbidden(AppError):
    status = 403


class NotFound(AppError):
    status = 404


class Conflict(AppError):
    status = 409


class Gone(AppError):
    status = 410


class PayloadTooLarge(AppError):
    status = 413


class UnsupportedMedia(AppError):
    status = 415


class Unprocessable(AppError):
    status = 422


class TooManyRequests(AppError):
    status = 429


class ErrorOut(BaseModel):
    """The body of every error response."""

    detail: str


ERROR_DESCRIPTIONS = {
    400: "The body could not be read (not JSON, not UTF-8, a broken multipart form)",
    401: "No valid bearer token: log in with POST /api/auth/login",
    403: "Your role, in the project or as an account, does not allow this",
    404: "Something the request names does not exist",
    409: "Not possible in the current state of what it names; the detail says why",
    410: "The file is no longer kept",
    413: "The body or upload is larger than the limit",
    415: "The file is not of a kind the server takes",
    422: "The request is invalid; the detail names each wrong field and why",
    429: "Too many failed logins: wait for Retry-After seconds",
}


def error_responses(*statuses: int) -> dict[int | str, dict[str, Any]]:
    """``responses=`` for a route or router: ``statuses`` with the ``{"detail": ...}`` body."""
    return {
        status: {"model": ErrorOut, "description": ERROR_DESCRIPTIONS[status]}
        for status in statuses
    }


def _location(loc: tuple | list) -> str:
    parts = [str(p) for p in loc if p not in ("body", "query", "path")]
    return ".".join(parts) or "request"


def install_error_handlers(app: FastAPI) -> None:
    @app.exception_handler(AppError)
    async def _app_error(_: Request, exc: AppError) -> JSONResponse:
        return JSONResponse({"detail": exc.detail}, status_code=exc.status, headers=exc.headers)

    @app.exception_handler(RequestValidationError)
    async def _validation(_: Request, exc: RequestValidationError) -> JSONResponse:
        messages = [f"{_location(e['loc'])}: {e['msg']}" for e in exc.errors()]
        return JSONResponse({"detail": "; ".join(messages)}, status_code=422)

    @app.exception_handler(StarletteHTTPException)
    async def _http(_: Request, exc: StarletteHTTPException) -> JSONResponse:
        detail = exc.detail if isinstance(exc.detail, str) else str(exc.detail)
        return JSONResponse({"detail": detail}, status_code=exc.status_code, headers=exc.headers)


def error_with_status(status: int, detail: str) -> AppError:
    """The AppError subclass for ``status`` (for errors raised below the API layer)."""
    for cls in AppError.__subclasses__():
        if cls.status == status:
            return cls(detail)
    error = AppError(detail)
    error.status = status
    return error
