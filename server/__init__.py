"""The tapvid-annotator service: HTTP API, storage, auth, jobs, workflow and the CLI.

May import ``assist`` and ``model``; they never import it. ``server.app.create_app`` builds
the ASGI app from a :class:`server.config.Settings`; ``server.cli`` is the console script.
"""
