"""Stage-1 objects of a video."""

from typing import Annotated

from fastapi import APIRouter, Query

from server.api.deps import Db, OnObject, OnVideo
from server.auth import has_role
from server.errors import Forbidden
from server.ids import Id
from server.schemas.objects import ObjectCreate, ObjectPublic, ObjectUpdate
from server.services import objects

router = APIRouter(tags=["objects"])


@router.post("/videos/{video_id}/objects", response_model=ObjectPublic, status_code=201)
def create_object(video_id: Id, body: ObjectCreate, user: OnVideo, db: Db) -> ObjectPublic:
    """Add a labelled object with its boxes (``{frame: [x0, y0, x1, y1]}``)."""
    with db.write() as session:
        return ObjectPublic.model_validate(
            objects.create_object(session, video_id=video_id, data=body, user=user)
        )


@router.get("/videos/{video_id}/objects", response_model=list[ObjectPublic])
def list_objects(
    video_id: Id,
    user: OnVideo,
    db: Db,
    deleted: Annotated[
        bool, Query(description="the deleted objects instead, to restore (leads)")
    ] = False,
) -> list[ObjectPublic]:
    """The video's objects."""
    if deleted and not has_role(user.role, "lead"):
        raise Forbidden("only a lead may list the deleted objects")
    with db.read() as session:
        found = objects.list_objects(session, video_id=video_id, deleted=deleted)
        return [ObjectPublic.model_validate(o) for o in found]


@router.delete("/objects/{object_id}", status_code=204)
def delete_object(object_id: Id, user: OnObject, db: Db) -> None:
    """Delete an object and its tracks (its author, or a lead once a track is reviewed);
    all of them are kept, to restore."""
    with db.write() as session:
        objects.delete_object(session, object_id=object_id, user=user)


@router.post("/objects/{object_id}/restore", response_model=ObjectPublic)
def restore_object(object_id: Id, user: OnObject, db: Db) -> ObjectPublic:
    """Undo a delete, with the tracks deleted with the object (a lead, or whoever deleted it)."""
    with db.write() as session:
        return ObjectPublic.model_validate(
            objects.restore_object(session, object_id=object_id, user=user)
        )


@router.put("/objects/{object_id}", response_model=ObjectPublic)
def update_object(object_id: Id, body: ObjectUpdate, user: OnObject, db: Db) -> ObjectPublic:
    """Change label or boxes; 409 when ``base_revision`` is not current."""
    with db.write() as session:
        return ObjectPublic.model_validate(
            objects.update_object(session, object_id=object_id, data=body, user=user)
        )
