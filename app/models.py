"""Pydantic models of the REST API (the boundary only; the planner works on its own dataclasses)."""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, ConfigDict, Field

#: ε must stay below half the 90° between actuator angles (planner.pipeline.plan checks the same).
MAX_EPSILON = 45.0
#: Most designs one plan may combine (the orientation search is exponential in k).
MAX_PLAN_DESIGNS = 8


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


class DesignOut(BaseModel):
    id: str
    name: str
    filename: str
    description: str = ""
    sheet: SheetSize
    validation: Validation
    created: float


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


class Health(BaseModel):
    status: Literal["ok"]
    version: str
    planner: bool = Field(description="the planning pipeline is importable")
    viewer: str | None = Field(None, description="URL of the 3-D viewer, if one is running")
