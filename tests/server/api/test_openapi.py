"""The OpenAPI document says what the API sends, and /docs shows it under the app's CSP.

Errors are ``{"detail": str}`` for every status, 422 included (not FastAPI's list of
validation errors); ids past the database's integer range are 422s that name the parameter
on both databases (not the driver's overflow, a 500); a rename to a taken name is a 409 like
a new project with it. ``test_api_fuzz.py`` checks the same against generated requests.
"""

from __future__ import annotations

from html.parser import HTMLParser
from typing import Any

import pytest

from server.ids import DB_INT_MAX
from tests.live import LiveServer

ERROR_SCHEMA = {"$ref": "#/components/schemas/ErrorOut"}
PUBLIC = {("get", "/api/health"), ("post", "/api/auth/login")}


def operations(document: dict[str, Any]) -> list[tuple[str, str, dict[str, Any]]]:
    return [
        (method, path, operation)
        for path, item in document["paths"].items()
        for method, operation in item.items()
    ]


def test_every_error_is_documented_as_a_detail_string(service: LiveServer) -> None:
    with service.client() as client:
        document = client.get("/openapi.json").json()
    schemas = document["components"]["schemas"]
    assert schemas["ErrorOut"]["properties"] == {"detail": {"type": "string", "title": "Detail"}}
    assert schemas["ErrorOut"]["required"] == ["detail"]
    assert "HTTPValidationError" not in schemas and "ValidationError" not in schemas
    for method, path, operation in operations(document):
        responses = operation["responses"]
        for status, response in responses.items():
            if status.startswith("4"):
                content = response["content"]
                assert content == {"application/json": {"schema": ERROR_SCHEMA}}, (path, status)
        if operation.get("parameters") or operation.get("requestBody"):
            assert "422" in responses, (method, path)
        if (method, path) not in PUBLIC:
            assert "401" in responses, (method, path)


def test_path_ids_are_documented_with_their_range(service: LiveServer) -> None:
    with service.client() as client:
        document = client.get("/openapi.json").json()
    ids = [
        (path, parameter)
        for _, path, operation in operations(document)
        for parameter in operation.get("parameters", [])
        if parameter["name"].endswith("_id")
    ]
    assert len(ids) > 40
    for path, parameter in ids:
        schema = parameter["schema"]
        schema = next((s for s in schema.get("anyOf", []) if s["type"] == "integer"), schema)
        assert (schema["minimum"], schema["maximum"]) == (1, DB_INT_MAX), (path, parameter)


@pytest.mark.parametrize("value", [DB_INT_MAX + 1, 2**63, 10**30, 0])
def test_ids_out_of_range_are_422_not_500(service: LiveServer, video: dict, value: int) -> None:
    vid, pid = video["id"], service.project_id
    keyframes = [{"t": 0, "x": 1, "y": 1, "kind": "ENTER"}]
    with service.client("lead") as client:
        track = client.post(f"/api/videos/{vid}/tracks", json={"keyframes": keyframes}).json()
        task = client.get(f"/api/projects/{pid}/tasks").json()[0]
        requests = [
            ("GET", f"/api/projects/{value}", None, "project_id"),
            ("GET", f"/api/videos/{value}/frames/0", None, "video_id"),
            ("PATCH", f"/api/projects/{pid}/members/{value}", {"role": "lead"}, "user_id"),
            ("PATCH", f"/api/users/{value}", {"active": False}, "user_id"),
            ("GET", f"/api/tasks/next?kind=points&project_id={value}", None, "project_id"),
            ("GET", f"/api/tracks/{track['id']}/score?revision={value}", None, "revision"),
            ("POST", f"/api/tasks/{task['id']}/assign", {"user_id": value}, "user_id"),
            ("POST", f"/api/videos/{vid}/prelabels", {"object_ids": [value]}, "object_ids"),
        ]
        for method, url, body, name in requests:
            response = client.request(method, url, json=body)
            assert response.status_code == 422, (url, response.text)
            detail = response.json()["detail"]
            assert isinstance(detail, str) and name in detail, (url, detail)
        # A body field that names a row is an Id too.
        keyframed = {"keyframes": keyframes, "object_id": value}
        response = client.post(f"/api/videos/{vid}/tracks", json=keyframed)
        assert response.status_code == 422, response.text
        assert "object_id" in response.json()["detail"], response.text
        # The largest id in range is a 404 like any id that names nothing.
        response = client.get(f"/api/projects/{DB_INT_MAX}")
        assert response.status_code in (403, 404), response.text


def test_renaming_a_project_to_a_taken_name_is_409(service: LiveServer) -> None:
    other = service.create_project("Birds 2027")
    with service.client("lead") as client:
        taken = client.patch(f"/api/projects/{service.project_id}", json={"name": "Birds 2027"})
        assert taken.status_code == 409, taken.text
        assert taken.json() == {"detail": "a project named 'Birds 2027' already exists"}
        assert client.get(f"/api/projects/{service.project_id}").json()["name"] == "Test project"
        again = client.patch(f"/api/projects/{other['id']}", json={"name": "Birds 2027"})
        assert again.status_code == 200, again.text  # its own name is no conflict
        free = client.patch(f"/api/projects/{other['id']}", json={"name": "Birds 2028"})
        assert free.status_code == 200 and free.json()["name"] == "Birds 2028"


class _Page(HTMLParser):
    """The URLs a page loads, and whether it has inline scripts or styles."""

    def __init__(self) -> None:
        super().__init__()
        self.scripts: list[str] = []
        self.styles: list[str] = []
        self.inline: list[str] = []
        self._in_script = False

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        found = dict(attrs)
        if "style" in found or tag == "style" or any(a.startswith("on") for a in found):
            self.inline.append(tag)
        if tag == "script":
            self._in_script = True
            if found.get("src"):
                self.scripts.append(found["src"] or "")
        if tag == "link" and found.get("href"):
            self.styles.append(found["href"] or "")

    def handle_endtag(self, tag: str) -> None:
        if tag == "script":
            self._in_script = False

    def handle_data(self, data: str) -> None:
        if self._in_script and data.strip():
            self.inline.append("script")


def test_docs_load_swagger_ui_from_the_server_under_its_csp(service: LiveServer) -> None:
    with service.client() as client:
        docs = client.get("/docs")
        assert docs.status_code == 200 and docs.headers["content-type"].startswith("text/html")
        policy = dict(
            (directive.split(" ", 1) + [""])[:2]
            for directive in docs.headers["content-security-policy"].split("; ")
        )
        page = _Page()
        page.feed(docs.text)
        # Only files from the server itself: what script-src and style-src 'self' allow.
        assert policy["script-src"] == "'self'" and policy["style-src"] == "'self'", policy
        assert "connect-src" not in policy and policy["default-src"] == "'self'"  # the fetch
        assert page.inline == [], "the CSP blocks inline scripts, styles and handlers"
        assert len(page.scripts) == 2 and len(page.styles) == 2, (page.scripts, page.styles)
        for url in page.scripts + page.styles:
            assert url.startswith("/") and not url.startswith("//"), url
            asset = client.get(url)
            assert asset.status_code == 200, url
            kind = asset.headers["content-type"]
            if url in page.scripts:
                assert kind.startswith("text/javascript"), (url, kind)
        bundle, init = page.scripts
        assert "SwaggerUIBundle" in client.get(bundle).text[:2000]
        assert '"url": "/openapi.json"' in client.get(init).text
        assert client.get("/openapi.json").status_code == 200
        assert client.get("/redoc").status_code != 200  # FastAPI's CDN page is gone
