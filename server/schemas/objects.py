"""Object bodies (``/api/videos/{id}/objects``, ``/api/objects/{id}``): a labelled object
of a video with its stage-1 boxes, one ``Box`` per frame that has one."""

from __future__ import annotations

from datetime import datetime

from pydantic import BaseModel, ConfigDict, Field

Box = tuple[float, float, float, float]


class ObjectCreate(BaseModel):
    model_config = ConfigDict(extra="forbid")
    label: str = Field(min_length=1, max_length=200)
    boxes: dict[int, Box] = Field(default_factory=dict)


class ObjectUpdate(BaseModel):
    model_config = ConfigDict(extra="forbid")
    base_revision: int
    label: str | None = Field(default=None, min_length=1, max_length=200)
    boxes: dict[int, Box] | None = None


class ObjectPublic(BaseModel):
    model_config = ConfigDict(from_attributes=True)
    id: int
    video_id: int
    label: str
    boxes: dict[int, Box]
    revision: int
    created_by: int | None
    updated_at: datetime
    deleted_at: datetime | None = Field(
        default=None, description="set while deleted (POST /api/objects/{id}/restore)"
    )
    deleted_by: int | None = None
