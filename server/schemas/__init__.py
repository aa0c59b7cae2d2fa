"""Request and response bodies of the API, one module per resource, separate per direction
so nothing leaks (``TrackCreate``, ``TrackUpdate``, ``TrackPublic``).

Import a body from its resource's module (``from server.schemas.tracks import TrackPublic``);
this package re-exports nothing. Schemas import only pydantic, ``server.ids`` and each other:
turning a service's result into a body is the route's work.
"""
