"""The demo project behind ``make demo``: three users, a project and a synthetic video.

Idempotent: running it again reuses what exists. The video comes from the synthetic
generator (``scenes.gentle``), so the demo needs nothing downloaded.
"""

from __future__ import annotations

import tempfile
from pathlib import Path

from sqlalchemy import select

from scenes.gentle import make_video
from scenes.render import write_video
from server.app import open_storage
from server.auth import Passwords
from server.cli.run_here import add_video_file
from server.config import Settings
from server.db.models import Project, User, Video
from server.schemas.projects import ProjectCreate
from server.services.members import add_member, role_in
from server.services.projects import create_project
from server.services.users import create_user

DEMO_PROJECT = "Demo"
DEMO_USERS = (
    ("lead", "lead", "demo-lead-pass"),
    ("reviewer", "reviewer", "demo-reviewer-pass"),
    ("annotator", "annotator", "demo-annotator-pass"),
)


def ensure_demo(settings: Settings) -> int:
    """Create whatever of the demo is missing; return the demo project's id."""
    db, _ = open_storage(settings)
    passwords = Passwords(settings.argon2_time_cost, settings.argon2_memory_kib)
    with db.write() as session:
        for name, role, password in DEMO_USERS:
            if session.scalar(select(User.id).where(User.username == name)) is None:
                create_user(
                    session, passwords=passwords, username=name, password=password, role=role
                )
        project_id = session.scalar(select(Project.id).where(Project.name == DEMO_PROJECT))
        if project_id is None:
            data = ProjectCreate(
                name=DEMO_PROJECT,
                description="A synthetic video with camera shake and moving objects.",
            )
            project_id = create_project(session, data=data, user=None).id
        for name, role, _ in DEMO_USERS:  # the demo's users work in its project
            user_id = session.scalar(select(User.id).where(User.username == name))
            if role_in(session, user_id=user_id, project_id=project_id) is None:
                add_member(session, project_id=project_id, username=name, role=role, added_by=None)
        session.commit()
        has_video = session.scalar(
            select(Video.id).where(Video.project_id == project_id, Video.status == "ready")
        )
    if has_video is None:
        print("Making the demo video (synthetic, 120 frames at 640x360)...")
        with tempfile.TemporaryDirectory() as folder:
            path = Path(folder) / "demo-shaky-scene.mp4"
            write_video(make_video(seed=2026, n_frames=120, height=360, width=640), path)
            add_video_file(settings, project_id, path)
    db.dispose()
    return project_id
