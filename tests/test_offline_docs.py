"""The API docs work with no internet: Swagger UI (``/docs``) and ReDoc (``/redoc``) load their
scripts, styles and icon from the app itself (the assets packaged with fastapi-offline), never
from a CDN (docs/design.md §5). The browser test renders them with the network blocked."""

import re
from urllib.parse import urlsplit

import pytest
from fastapi.testclient import TestClient

from app.server import create_app

#: Every URL a page can load: src/href attributes, ReDoc's spec-url, Swagger UI's ``url:`` option,
#: CSS url(…) and @import.
URL_RE = re.compile(r"""(?:\b(?:src|href|spec-url)\s*=\s*|\burl\s*:\s*|url\(\s*|@import\s+)["']?([^"')\s>]+)""")


@pytest.fixture
def client(tmp_path):
    with TestClient(create_app(tmp_path / "data", jobs_mode="thread")) as c:
        yield c


@pytest.mark.parametrize("path,asset", [("/docs", "swagger-ui-bundle.js"), ("/redoc", "redoc.standalone.js")])
def test_docs_pages_reference_only_local_urls(client, path, asset):
    r = client.get(path)
    assert r.status_code == 200 and r.headers["content-type"].startswith("text/html")
    html = r.text
    refs = URL_RE.findall(html)
    assert any(ref.endswith(asset) for ref in refs), refs
    assert "openapi.json" in " ".join(refs)
    for ref in refs:
        parts = urlsplit(ref)
        assert not parts.scheme and not parts.netloc and ref.startswith("/"), f"{path} loads {ref!r} from elsewhere"
        got = client.get(ref)
        assert got.status_code == 200 and len(got.content) > 0, f"{path}: {ref} → {got.status_code}"
    # no absolute URL anywhere in the page (a CDN, Google Fonts, the Swagger validator badge)
    assert not re.search(r"https?://", html), re.findall(r"https?://\S+", html)
    assert "fonts.googleapis" not in html and "cdn." not in html


def test_docs_assets_are_the_packaged_ones(client):
    """The scripts served are the real bundles (not empty stand-ins) with the right media types."""
    js = client.get("/static-offline-docs/swagger-ui-bundle.js")
    css = client.get("/static-offline-docs/swagger-ui.css")
    redoc = client.get("/static-offline-docs/redoc.standalone.js")
    assert "javascript" in js.headers["content-type"] and len(js.content) > 500_000 and b"SwaggerUIBundle" in js.content
    assert css.headers["content-type"].startswith("text/css") and b".swagger-ui" in css.content
    assert "javascript" in redoc.headers["content-type"] and len(redoc.content) > 500_000 and b"Redoc" in redoc.content
    # the validator badge (which calls validator.swagger.io) is switched off
    assert '"validatorUrl": null' in client.get("/docs").text
