"""Services: keyword-only functions over a session, one module per resource.

They are the only code that commits, and they raise ``server.errors`` exceptions for
anything a client did wrong.
"""
