"""The media store: each video's source, frames and flow, and the files of exports and imports,
behind one interface (``server.media.store.MediaStore``) with two backends, chosen by the
``TAPVID_MEDIA_URL`` setting (``open_media``):

- unset: a local folder, ``TAPVID_MEDIA_DIR`` (default ``DATA_DIR/media``):
  ``server.media.local.LocalMedia``;
- ``s3://BUCKET/PREFIX``: S3-compatible object storage (``TAPVID_S3_ENDPOINT_URL``, and the
  standard ``AWS_*`` variables for the credentials): ``server.media.s3.S3Media``. Every
  machine, the API's and the workers', reads and writes the same bucket, and its own data
  folder holds only its scratch (``DATA_DIR/scratch``): uploads being received, and the
  working files of the jobs it runs (a source being decoded, frames before they are
  uploaded, an export being written), each removed when its step ends.

Layout, the same under the folder and under the bucket's prefix::

    uploads/<random>.<ext>          an upload being received or checked (always on the machine
                                    that receives it: the folder, or the scratch with S3)
    videos/<id>/source.<ext>        the uploaded file, kept for provenance
    videos/<id>/frames/000000.jpg   decoded frames, by decode-order index (``.png`` for
                                    imported videos, whose frames are kept losslessly)
    videos/<id>/frames.partial/     frames of an ingest in progress (removed on failure; in
                                    the folder only: with S3 they are decoded in the scratch)
    videos/<id>/flow.zarr/          forward and backward flow (``opticalflow.store``)
    exports/<id>/<file>             a TAP-Vid export (a pickle, or a zip of shards)
    imports/<id>/                   an uploaded TAP-Vid dataset being imported

Every location is built by the backend from ids and names that it checks, so no user-given
name reaches outside the folder or the prefix.
"""

from __future__ import annotations

from server.config import Settings
from server.media.local import LocalMedia
from server.media.s3 import S3Media
from server.media.store import FRAME_MEDIA_TYPES, MediaStore, StoredFile, decode_frame

__all__ = [
    "FRAME_MEDIA_TYPES",
    "LocalMedia",
    "MediaStore",
    "S3Media",
    "StoredFile",
    "decode_frame",
    "open_media",
]


def open_media(settings: Settings) -> MediaStore:
    """The media store that ``settings`` name (``media_url``, else ``media_root``)."""
    if not settings.media_url:
        return LocalMedia(settings.media_root)
    return S3Media(
        settings.media_url,
        endpoint_url=settings.s3_endpoint_url,
        scratch=settings.data_dir / "scratch",
    )
