"""The whole OpenAPI document fuzzed against the app with schemathesis (docs/design.md §5): for every
operation, generated requests (valid and not) never get a 5xx, and every answer matches the
response schema the document states. A few examples per operation keep it to seconds; the planner
is the stand-in of ``test_api`` (the fuzz is about the service, not the planning)."""

import tempfile

import pytest
from hypothesis import HealthCheck, Phase, settings
from starlette.testclient import TestClient

schemathesis = pytest.importorskip("schemathesis")
from schemathesis.specs.openapi.checks import response_schema_conformance  # noqa: E402

from app.server import create_app  # noqa: E402
from schemathesis.checks import not_a_server_error  # noqa: E402
from test_api import design_doc, line_plan  # noqa: E402

APP = create_app(tempfile.mkdtemp(prefix="selffold-fuzz-"), jobs_mode="thread", plan_fn=line_plan)
schema = schemathesis.openapi.from_asgi("/openapi.json", APP)


@pytest.fixture(scope="module", autouse=True)
def running_app():
    """The app's lifespan (store, job runner, upload checker) around the whole module, with one
    design and one plan in the store so that list routes answer with content."""
    with TestClient(APP) as client:
        did = client.post("/api/designs", files={"file": ("fold.json", design_doc(), "application/json")}).json()["id"]
        client.post("/api/plans", json={"designs": [did]})
        yield client


@schema.parametrize()
@settings(max_examples=6, deadline=None, database=None, phases=[Phase.explicit, Phase.generate],
          suppress_health_check=list(HealthCheck))
def test_no_server_error_and_responses_match_the_schema(case):
    response = case.call()
    case.validate_response(response, checks=(not_a_server_error, response_schema_conformance))
