"""Stage-1 objects of a video."""

from fastapi import APIRouter

from server.api.deps import CurrentUser, ReadSession, WriteSession
from server.schemas import ObjectCreate, ObjectPublic, ObjectUpdate
from server.services import objects

router = APIRouter(tags=["objects"])


@router.post("/videos/{video_id}/objects", response_model=ObjectPublic, status_code=201)
def create_object(
    video_id: int, body: ObjectCreate, user: CurrentUser, writes: WriteSession
) -> ObjectPublic:
    """Add a labelled object with its boxes (``{frame: [x0, y0, x1, y1]}``)."""
    return ObjectPublic.model_validate(
        objects.create_object(writes, video_id=video_id, data=body, user=user)
    )


@router.get("/videos/{video_id}/objects", response_model=list[ObjectPublic])
def list_objects(video_id: int, _: CurrentUser, reads: ReadSession) -> list[ObjectPublic]:
    """The video's objects."""
    return [ObjectPublic.model_validate(o) for o in objects.list_objects(reads, video_id=video_id)]


@router.put("/objects/{object_id}", response_model=ObjectPublic)
def update_object(
    object_id: int, body: ObjectUpdate, user: CurrentUser, writes: WriteSession
) -> ObjectPublic:
    """Change label or boxes; 409 when ``base_revision`` is not current."""
    return ObjectPublic.model_validate(
        objects.update_object(writes, object_id=object_id, data=body, user=user)
    )
