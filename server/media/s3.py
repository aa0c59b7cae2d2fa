"""The media store in S3-compatible object storage: ``TAPVID_MEDIA_URL=s3://BUCKET/PREFIX``.

Objects are read and written with obstore (Python's binding of the Rust ``object_store``
crate, which zarr's own object-store backend wraps too); the flow stores go through
``zarr.storage.ObjectStore``, so ``opticalflow.store`` reads a block as an HTTP range request
of its shard. obstore reads the credentials and region from the standard ``AWS_*``
variables (or the machine's role); ``TAPVID_S3_ENDPOINT_URL`` names a storage other than AWS,
addressed path-style (``http://HOST:PORT/BUCKET/KEY``).

What a step needs as local files is in a working folder of the scratch
(``MediaStore._working_folder``): an ingest downloads the source there and decodes into it,
and the frames are uploaded before the video is marked ready; an export is written there and
uploaded before its job is done; an import downloads its dataset there. So the API needs no
worker's disk, nor a worker another's.
"""

from __future__ import annotations

import shutil
import threading
import time
from collections import OrderedDict, deque
from collections.abc import Iterator
from concurrent.futures import Future, ThreadPoolExecutor, as_completed
from contextlib import contextmanager
from pathlib import Path
from typing import Any
from urllib.parse import urlparse

import obstore
from obstore.store import S3Store
from zarr.storage import ObjectStore

from server.media.store import MediaStore, Progress, StoredFile, frame_name, safe_name

PARALLEL = 16  # objects uploaded, or frames read ahead, at a time
FLOW_CLIENTS = 64  # flow stores (a client each: 10 ms to make) kept open, the last used
CHUNK = 8 << 20  # bytes per piece of a download
PROGRESS_S = 0.25  # between reports of an upload's progress


def parse_s3_url(url: str) -> tuple[str, str]:
    """``(bucket, prefix)`` of ``s3://BUCKET/PREFIX`` (the prefix may be empty)."""
    parsed = urlparse(url)
    if parsed.scheme != "s3" or not parsed.netloc or parsed.query or parsed.fragment:
        raise ValueError(
            f"TAPVID_MEDIA_URL must be empty (the media folder) or s3://BUCKET/PREFIX, got {url!r}"
        )
    prefix = parsed.path.strip("/")
    for part in prefix.split("/") if prefix else ():
        safe_name(part)
    return parsed.netloc, prefix


class S3Media(MediaStore):
    def __init__(self, url: str, *, endpoint_url: str = "", scratch: Path) -> None:
        super().__init__(scratch)
        self.url = url
        self.bucket, self.prefix = parse_s3_url(url)
        self._options: dict[str, Any] = {}
        if endpoint_url:
            self._options["endpoint"] = endpoint_url
            self._options["client_options"] = {"allow_http": endpoint_url.startswith("http:")}
        self._store = self._client(self.prefix)
        self._flow: OrderedDict[int, ObjectStore] = OrderedDict()
        self._flow_lock = threading.Lock()

    def _client(self, prefix: str) -> S3Store:
        return S3Store(self.bucket, prefix=prefix or None, **self._options)

    def check(self) -> None:
        try:
            obstore.list_with_delimiter(self._store, None)
        except Exception as exc:
            reason = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
            raise ValueError(f"the media store {self.url} cannot be used: {reason}") from exc

    # --- keys and objects -------------------------------------------------------------------

    @staticmethod
    def _key(*parts: str | int) -> str:
        """The key of ``parts`` below the prefix: ints are ids, strings plain names."""
        return "/".join(str(int(p)) if isinstance(p, int) else safe_name(p) for p in parts)

    def _keys(self, *parts: str | int) -> list[str]:
        """Every key below ``parts`` (as a folder: ``videos/1`` is not ``videos/10``)."""
        listing = obstore.list(self._store, self._key(*parts), chunk_size=1000)
        return [meta["path"] for batch in listing for meta in batch]

    def _delete(self, *parts: str | int) -> None:
        keys = self._keys(*parts)
        if keys:
            obstore.delete(self._store, keys)

    def _get(self, key: str) -> bytes:
        try:
            return bytes(obstore.get(self._store, key).bytes())
        except FileNotFoundError:
            raise FileNotFoundError(f"{key} is not in the media store") from None

    def _download(self, key: str, target: Path) -> None:
        target.parent.mkdir(parents=True, exist_ok=True)
        with target.open("wb") as out:
            for chunk in obstore.get(self._store, key).stream(min_chunk_size=CHUNK):
                out.write(chunk)

    def _upload_folder(
        self, folder: Path, parts: tuple[str | int, ...], on_progress: Progress | None = None
    ) -> None:
        """Upload every file below ``folder`` to the same names below ``parts``, replacing
        what was there; ``on_progress`` sees the fraction uploaded."""
        files = sorted(path for path in folder.rglob("*") if path.is_file())
        keys = [self._key(*parts, *path.relative_to(folder).parts) for path in files]
        self._delete(*parts)
        reported = time.monotonic()
        with ThreadPoolExecutor(PARALLEL) as pool:
            futures = [
                pool.submit(obstore.put, self._store, k, p)
                for k, p in zip(keys, files, strict=True)
            ]
            try:
                for done, future in enumerate(as_completed(futures), 1):
                    future.result()
                    if on_progress and time.monotonic() - reported >= PROGRESS_S:
                        on_progress(done / len(files))
                        reported = time.monotonic()
            except BaseException:
                for future in futures:
                    future.cancel()
                raise

    # --- videos -----------------------------------------------------------------------------

    def store_source(self, video_id: int, upload: Path, suffix: str) -> None:
        self._delete("videos", video_id)
        obstore.put(self._store, self._key("videos", video_id, f"source{suffix}"), upload)
        upload.unlink()

    @contextmanager
    def fetch_source(self, video_id: int) -> Iterator[Path]:
        listing = obstore.list_with_delimiter(self._store, self._key("videos", video_id))
        found = sorted(
            meta["path"]
            for meta in listing["objects"]
            if meta["path"].rsplit("/", 1)[-1].startswith("source")
        )
        if not found:
            raise FileNotFoundError("the uploaded file is missing from the media store")
        with self._working_folder(f"source-{video_id}") as work:
            target = work / safe_name(found[0].rsplit("/", 1)[-1])
            self._download(found[0], target)
            yield target

    def remove_video(self, video_id: int) -> None:
        self._delete("videos", video_id)

    # --- frames -----------------------------------------------------------------------------

    @contextmanager
    def writing_frames(self, video_id: int, on_progress: Progress | None = None) -> Iterator[Path]:
        with self._working_folder(f"frames-{video_id}") as work:
            yield work / "frames"
            self.store_frames(video_id, work / "frames", on_progress)

    def store_frames(
        self, video_id: int, folder: Path, on_progress: Progress | None = None
    ) -> None:
        self._upload_folder(folder, ("videos", video_id, "frames"), on_progress)
        shutil.rmtree(folder)

    def read_frame(self, video_id: int, t: int, ext: str) -> bytes:
        return self._get(self._key("videos", video_id, "frames", frame_name(t, ext)))

    def read_frames(self, video_id: int, n_frames: int, ext: str) -> Iterator[bytes]:
        with ThreadPoolExecutor(PARALLEL) as pool:
            ahead: deque[Future[bytes]] = deque()
            try:
                for t in range(n_frames):
                    ahead.append(pool.submit(self.read_frame, video_id, t, ext))
                    if len(ahead) >= PARALLEL:
                        yield ahead.popleft().result()
                while ahead:
                    yield ahead.popleft().result()
            finally:
                for future in ahead:
                    future.cancel()

    # --- flow -------------------------------------------------------------------------------

    def flow_location(self, video_id: int) -> ObjectStore:
        """A zarr store rooted at ``videos/<id>/flow.zarr`` (rooted there, not at the prefix,
        so that zarr writes no group metadata of its own above it)."""
        video_id = int(video_id)
        with self._flow_lock:
            store = self._flow.pop(video_id, None)
            if store is None:
                key = self._key("videos", video_id, "flow.zarr")
                store = ObjectStore(self._client(f"{self.prefix}/{key}" if self.prefix else key))
            self._flow[video_id] = store
            while len(self._flow) > FLOW_CLIENTS:
                self._flow.popitem(last=False)
        return store

    def remove_flow(self, video_id: int) -> None:
        self._delete("videos", video_id, "flow.zarr")

    # --- exports ----------------------------------------------------------------------------

    @contextmanager
    def writing_export(self, export_id: int) -> Iterator[Path]:
        with self._working_folder(f"export-{export_id}") as work:
            yield work
            self._upload_folder(work, ("exports", export_id))

    def export_file(self, export_id: int, filename: str) -> StoredFile | None:
        key = self._key("exports", export_id, filename)
        try:
            size = obstore.head(self._store, key)["size"]
        except FileNotFoundError:
            return None

        def chunks() -> Iterator[bytes]:
            for chunk in obstore.get(self._store, key).stream(min_chunk_size=CHUNK):
                yield bytes(chunk)

        return StoredFile(size, None, chunks)

    def remove_export(self, export_id: int) -> None:
        self._delete("exports", export_id)

    # --- imports ----------------------------------------------------------------------------

    def store_import(self, import_id: int, upload: Path, name: str) -> None:
        self._delete("imports", import_id)
        if upload.is_dir():
            self._upload_folder(upload, ("imports", import_id, name))
            shutil.rmtree(upload)
        else:
            obstore.put(self._store, self._key("imports", import_id, name), upload)
            upload.unlink()

    @contextmanager
    def fetch_import(self, import_id: int) -> Iterator[Path]:
        base = self._key("imports", import_id)
        with self._working_folder(f"import-{import_id}") as work:
            for key in self._keys("imports", import_id):
                parts = key[len(base) + 1 :].split("/")
                self._download(key, work.joinpath(*map(safe_name, parts)))
            yield work

    def remove_import(self, import_id: int) -> None:
        self._delete("imports", import_id)
