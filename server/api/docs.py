"""Swagger UI at ``/docs``, served by the server itself, under the app's strict CSP.

FastAPI's own page loads Swagger UI from a CDN and starts it with an inline script. The CSP
(``script-src 'self'; style-src 'self'``) blocks both, so that page stayed blank, and a
server need not reach a CDN anyway. FastAPI can point its page at local assets, but its
inline script would still need an exception in the policy. So this page loads Swagger UI's
bundle and stylesheet from the pinned ``fastapi-offline`` package (MIT; the files are Swagger
UI's, Apache-2.0), served under ``/docs/assets/``, and starts it from a script file of its
own: the policy of every other page holds for this one unchanged.
"""

from __future__ import annotations

import importlib.resources
import json
from html import escape
from pathlib import Path

from fastapi import FastAPI, Response
from fastapi.responses import HTMLResponse
from fastapi.staticfiles import StaticFiles

# The Swagger UI build that fastapi-offline ships (swagger-ui-bundle.js, swagger-ui.css).
ASSETS = Path(str(importlib.resources.files("fastapi_offline") / "static"))
ASSETS_URL = "/docs/assets"
DOCS_URL = "/docs"
INIT_URL = "/docs/swagger-init.js"
PRESETS = "[SwaggerUIBundle.presets.apis, SwaggerUIBundle.SwaggerUIStandalonePreset]"


def install_docs(app: FastAPI) -> None:
    """Serve Swagger UI for ``app.openapi_url`` at ``/docs``. The app must have been made with
    ``docs_url=None`` (no CDN page of FastAPI's), and this must come before a mount at ``/``."""
    assert app.openapi_url is not None
    title = escape(f"{app.title} - API")
    page = f"""<!doctype html>
<html lang="en">
<head>
<meta charset="utf-8">
<title>{title}</title>
<link rel="icon" type="image/png" href="{ASSETS_URL}/favicon.png">
<link rel="stylesheet" href="{ASSETS_URL}/swagger-ui.css">
</head>
<body>
<div id="swagger-ui"></div>
<script src="{ASSETS_URL}/swagger-ui-bundle.js"></script>
<script src="{INIT_URL}"></script>
</body>
</html>
"""
    options = {
        "url": app.openapi_url,
        "dom_id": "#swagger-ui",
        "layout": "BaseLayout",
        "deepLinking": True,
        "showExtensions": True,
        "showCommonExtensions": True,
        "validatorUrl": None,  # it would send the document to a public validator
    }
    init = f"window.ui = SwaggerUIBundle({{...{json.dumps(options)}, presets: {PRESETS}}});\n"
    app.mount(ASSETS_URL, StaticFiles(directory=ASSETS), name="docs-assets")

    @app.get(DOCS_URL, include_in_schema=False)
    def swagger_ui() -> HTMLResponse:
        return HTMLResponse(page)

    @app.get(INIT_URL, include_in_schema=False)
    def swagger_init() -> Response:
        return Response(init, media_type="text/javascript")
