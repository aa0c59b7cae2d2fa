"""Double annotation for inter-rater agreement: mark (and unmark) a video, read the agreement
report."""

from typing import Any

from fastapi import APIRouter, Response

from server.api.deps import Db, LeadOfProject, LeadOnVideo
from server.ids import Id
from server.services import double

router = APIRouter(tags=["agreement"])


@router.post("/videos/{video_id}/double", status_code=201)
def mark_double(video_id: Id, user: LeadOnVideo, db: Db) -> dict[str, Any]:
    """Mark a video for independent double annotation: a ``double`` task with the first
    round's query points (each track's first ENTER keyframe) for someone who has not seen it."""
    with db.write() as session:
        marked = double.mark(session, video_id=video_id, user=user)
        return {
            "video_id": marked.video_id,
            "task_id": marked.task_id,
            "queries": marked.queries,
            "second_annotator_id": marked.second_annotator_id,
        }


@router.delete("/videos/{video_id}/double", status_code=204)
def unmark_double(video_id: Id, _: LeadOnVideo, db: Db, discard: bool = False) -> Response:
    """Undo the mark: its ``double`` task, the mark and the second tracks go, and the video may
    be marked again. 409 when a second track has saved edits or comments, or when the task is
    done (the video would leave the agreement report), unless ``discard=true``."""
    with db.write() as session:
        double.unmark(session, video_id=video_id, discard=discard)
    return Response(status_code=204)


@router.get("/projects/{project_id}/agreement")
def agreement_report(project_id: Id, _: LeadOfProject, db: Db) -> dict[str, Any]:
    """Agreement of the second annotation with the first, per video and pooled: occlusion
    accuracy and ``<delta^x`` at 1, 2, 4, 8, 16 px at 256x256 (``model.tapvid.agreement``)."""
    with db.read() as session:
        return double.report(session, project_id=project_id)
