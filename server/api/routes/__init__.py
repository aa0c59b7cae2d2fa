"""One router per resource; ``ROUTERS`` is what the app mounts under ``/api``."""

from server.api.routes import (
    auth,
    dashboard,
    double,
    exports,
    health,
    imports,
    model,
    objects,
    projects,
    reviews,
    stats,
    tasks,
    tracks,
    users,
    videos,
)

ROUTERS = [
    health.router,
    auth.router,
    users.router,
    projects.router,
    videos.router,
    objects.router,
    tracks.router,
    exports.router,
    imports.router,
    stats.router,
    tasks.router,
    reviews.router,
    dashboard.router,
    model.router,
    double.router,
]
