"""One router per resource; ``ROUTERS`` is what the app mounts under ``/api``, each with the
error responses its operations document (a route adds its own others, such as 410 or 415).
Every operation but health and login needs a bearer token."""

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
from server.errors import error_responses

API_ERRORS = error_responses(400, 401, 403, 404, 409, 413, 422)

ROUTERS = [
    (health.router, {}),
    (auth.router, error_responses(400, 401, 413, 422, 429)),
    (users.router, API_ERRORS),
    (projects.router, API_ERRORS),
    (videos.router, API_ERRORS),
    (objects.router, API_ERRORS),
    (tracks.router, API_ERRORS),
    (exports.router, API_ERRORS),
    (imports.router, API_ERRORS),
    (stats.router, API_ERRORS),
    (tasks.router, API_ERRORS),
    (reviews.router, API_ERRORS),
    (dashboard.router, API_ERRORS),
    (model.router, API_ERRORS),
    (double.router, API_ERRORS),
]
