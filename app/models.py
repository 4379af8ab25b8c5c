"""Pydantic models of the REST API: every request body and every JSON response (docs/design.md §5).

The boundary only; the planner works on its own dataclasses. Each route names its response model,
so the OpenAPI document at ``/openapi.json`` describes every answer, errors included
(:class:`ErrorOut`).
"""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, ConfigDict, Field

#: ε must stay below half the 90° between actuator angles (planner.pipeline.plan checks the same).
MAX_EPSILON = 45.0
#: Most designs one plan may combine (the orientation search is exponential in k).
MAX_PLAN_DESIGNS = 8


class ErrorOut(BaseModel):
    """Every 4xx: one line saying what is wrong and where."""

    detail: str


class SheetSize(BaseModel):
    nx: int
    ny: int


class Validation(BaseModel):
    """What the upload checks found (a refused upload never gets here: it is a 4xx)."""

    valid: bool
    creases: int = Field(description="unit hinges with a nonzero fold angle")
    mountains: int
    valleys: int
    max_closure: float = Field(description="largest vertex closure residual ‖F − I‖ of the folded state")
    messages: list[str] = []


class CreaseDoc(BaseModel):
    model_config = ConfigDict(extra="allow", populate_by_name=True)

    from_: list[int] = Field(alias="from", serialization_alias="from")
    to: list[int]
    angle: int | float = Field(description="fold angle in degrees, valley > 0, mountain < 0")


class DesignDocument(BaseModel):
    """A design as canonical ``selffold.design/1`` JSON (docs/design.md §4)."""

    model_config = ConfigDict(extra="allow", populate_by_name=True)

    schema_: str = Field(alias="schema", serialization_alias="schema")
    name: str
    sheet: SheetSize
    creases: list[CreaseDoc]


class DesignOut(BaseModel):
    id: str
    name: str
    filename: str
    description: str = ""
    sheet: SheetSize
    validation: Validation
    created: float


class DesignDetail(DesignOut):
    """An uploaded design with its canonical document."""

    design: DesignDocument


class SampleOut(BaseModel):
    name: str
    description: str = ""
    sheet: SheetSize
    creases: int


class PlanRequest(BaseModel):
    model_config = ConfigDict(extra="forbid")

    designs: list[str] = Field(min_length=1, max_length=MAX_PLAN_DESIGNS,
                               description="design ids (from POST /api/designs) or sample names")
    model: Literal["edge", "thread"] = "edge"
    objective: Literal["actuators", "groups", "biedges", "none"] = "actuators"
    epsilon: float = Field(5.0, gt=0.0, lt=MAX_EPSILON, description="discrete-plan tolerance in degrees, in (0, 45)")


class PlanCreated(BaseModel):
    id: str
    status: str


class PlanOut(BaseModel):
    id: str
    status: Literal["queued", "running", "done", "failed"]
    progress: float
    stage: str
    metrics: dict | None = None
    report: dict | None = None
    error: str | None = None
    request: dict
    created: float
    finished: float | None = None
    files: list[str] = []


class FileOut(BaseModel):
    name: str
    size: int
    url: str


class ViewCrease(BaseModel):
    model_config = ConfigDict(extra="allow")

    hinge: list[list[int]]
    final: float
    group: int | str | None = None
    angles: list[float]


class ViewDesign(BaseModel):
    model_config = ConfigDict(extra="allow")

    name: str
    orientation: str | None = None
    times: list[float]
    phase_times: list[float]
    phase_groups: list[list[int | str]]
    creases: list[ViewCrease]


class PlanView(BaseModel):
    """A plan as the viewer shows it: per design each crease's fold angle over time (Fig. 8)."""

    model_config = ConfigDict(extra="allow")

    sheet: SheetSize
    model: str | None = None
    designs: list[ViewDesign]
    groups: list[dict] = []
    bidirectional: list[list[list[int]]] = []


class ViewerInfo(BaseModel):
    running: bool
    port: int | None = None
    url: str | None = None


class Health(BaseModel):
    status: Literal["ok"]
    version: str
    planner: bool = Field(description="the planning pipeline is importable")
    viewer: str | None = Field(None, description="URL of the 3-D viewer, if one is running")
