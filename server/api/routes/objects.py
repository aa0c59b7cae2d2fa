"""Stage-1 objects of a video."""

from fastapi import APIRouter

from server.api.deps import Db, OnObject, OnVideo
from server.ids import Id
from server.schemas import ObjectCreate, ObjectPublic, ObjectUpdate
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
def list_objects(video_id: Id, _: OnVideo, db: Db) -> list[ObjectPublic]:
    """The video's objects."""
    with db.read() as session:
        return [
            ObjectPublic.model_validate(o) for o in objects.list_objects(session, video_id=video_id)
        ]


@router.put("/objects/{object_id}", response_model=ObjectPublic)
def update_object(object_id: Id, body: ObjectUpdate, user: OnObject, db: Db) -> ObjectPublic:
    """Change label or boxes; 409 when ``base_revision`` is not current."""
    with db.write() as session:
        return ObjectPublic.model_validate(
            objects.update_object(session, object_id=object_id, data=body, user=user)
        )
