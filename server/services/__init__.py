"""Services: keyword-only functions over a session, one module per resource.

A request's work commits here (routes only call them; job bodies in ``server.jobs`` commit
their own steps), and they raise ``server.errors`` exceptions for anything a client did wrong.
Fetching a row by id or answering 404 is ``services.lookup.get_or_404``.
"""
