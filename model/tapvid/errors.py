"""The one exception of ``model.tapvid``: a TAP-Vid pickle (or a record bound for one) is bad.

It lives in its own module so the readers, the writers and their callers (the server's
upload and export jobs) can import it without importing each other.
"""


class TapVidFormatError(ValueError):
    """A TAP-Vid dataset or record breaks the format; the message names the file, the video
    and the problem (a missing key, a shape, a dtype, a non-finite or out-of-range value,
    a truncated pickle, a wrong top-level type).

    A subclass of ``ValueError`` so callers that validate generically still catch it.
    """
