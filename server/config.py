"""Settings: one source of truth for every knob (name, default, help, ``TAPVID_*`` variable).

The CLI, the app factory and the docs read the same table, so a setting is added in one
place. Values come from keyword arguments first, then ``TAPVID_<NAME>`` variables, then the
defaults below.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field, fields
from pathlib import Path

from opticalflow.engines import FlowEngineUnavailable, get_engine


def _setting(default: object, help: str) -> object:
    return field(default=default, metadata={"help": help})


@dataclass(frozen=True)
class Settings:
    """Everything the service can be configured with; see ``docs/settings.md``."""

    data_dir: Path = _setting(Path("data"), "Folder for the SQLite file and the media store.")
    database_url: str = _setting(
        "",
        "SQLAlchemy URL; empty means SQLite at DATA_DIR/tapvid.sqlite3. "
        "PostgreSQL: postgresql+psycopg://user@host/db",
    )
    media_dir: Path | None = _setting(None, "Storage root for frames and flow (DATA_DIR/media).")
    media_url: str = _setting(
        "",
        "Where the media (sources, frames, flow, exports, imports) live: empty means the local "
        "folder above; s3://BUCKET/PREFIX means S3-compatible object storage, with "
        "TAPVID_S3_ENDPOINT_URL and the standard AWS_ACCESS_KEY_ID, AWS_SECRET_ACCESS_KEY and "
        "AWS_DEFAULT_REGION variables. DATA_DIR then holds only uploads being received and "
        'jobs\' working files (DATA_DIR/scratch); docs/team.md, "Media on S3".',
    )
    s3_endpoint_url: str = _setting(
        "",
        "The S3 API of TAPVID_MEDIA_URL=s3://... when it is not AWS (SeaweedFS, MinIO, Ceph, "
        "...): http(s)://HOST:PORT; empty means AWS S3.",
    )
    max_upload_mb: int = _setting(2048, "Largest accepted upload, in MiB (413 above it).")
    max_frame_height: int = _setting(1080, "Frames taller than this are scaled down on ingest.")
    max_frame_megapixels: float = _setting(
        40.0,
        "Largest frame accepted, in megapixels (width x height, before scaling down); checked "
        "from the file's headers before decoding (413 above it).",
    )
    max_decoded_gib: float = _setting(
        128.0,
        "Most RGB data one video may decode to, in GiB (frames x width x height x 3): about "
        "20000 frames of 1080p. Checked from the headers where they say, else while decoding.",
    )
    max_frames: int = _setting(20000, "Longest accepted video, in frames.")
    max_import_videos: int = _setting(
        2000, "Most videos one TAP-Vid import may hold (TAP-Vid-Kinetics has 1144)."
    )
    image_fps: float = _setting(25.0, "Frame rate recorded for zips and folders of images.")
    jpeg_quality: int = _setting(92, "JPEG quality of stored frames (1-100).")
    token_ttl_hours: float = _setting(24.0 * 7, "Lifetime of a login token, in hours.")
    login_free_failures: int = _setting(5, "Failed logins per user name before slowing down.")
    argon2_time_cost: int = _setting(3, "Argon2id iterations for password hashes.")
    argon2_memory_kib: int = _setting(65536, "Argon2id memory for password hashes, in KiB.")
    workers: int = _setting(
        2,
        "Job worker threads per queue (ingest, flow, export, import, score) in serve's in-process "
        "workers, and the default of worker --concurrency; the model queue runs one job at a "
        "time per process.",
    )
    queue_url: str = _setting(
        "",
        "Where jobs wait for workers: empty means embedded (a queue file in DATA_DIR, run by "
        "serve itself); redis://HOST:PORT/DB puts them on Redis, for worker processes on "
        "other machines (tapvid-annotator worker).",
    )
    queue_name: str = _setting(
        "tapvid",
        "Prefix of the queue names (NAME-ingest, NAME-flow, ...): deployments that share one "
        "Redis database need different names.",
    )
    job_lease_s: float = _setting(
        30.0,
        "A running job whose worker has shown no sign of life for this long, in seconds, is "
        "taken for interrupted (its worker died) and runs again (workers report every "
        "sixth of it).",
    )
    exports_keep: int = _setting(
        5,
        "Finished exports per project whose files are kept; when one more finishes, the "
        "oldest files are deleted (the export stays listed, marked removed). 0 keeps all.",
    )
    flow_engine: str = _setting(
        "dis",
        "Optical flow engine of the track assist (opticalflow.engines: dis, dis-medium, dis-fast, "
        "farneback, deepflow); 'off' computes no flow, so every track interpolates linearly. "
        "deepflow needs fewer clicks on hard footage, its flow taking about 25x as long as "
        "dis's: for short clips.",
    )
    flow_skips: str = _setting(
        "16",
        "Frame intervals, comma-separated, of the extra flow stored with each video's "
        "(between frames that many apart), so that a point chained along the flow steps over "
        "an occluder instead of being dragged off by it: the track after a lone ENTER and the "
        "pre-labels use it. Each interval costs about as much flow time and space again as "
        "the video's own; empty stores none.",
    )
    flow_tile_cache_mb: int = _setting(
        256,
        "Decoded flow tiles kept in memory per process, in MiB, so that saves do not decode "
        "the same flow again (0: none).",
    )
    model_checkpoint: Path | None = _setting(
        None,
        "TAP-Net weights for pre-labels (empty: the shipped model/checkpoints/tapnet_small.pt).",
    )
    model_threads: int = _setting(
        1, "CPU threads torch may use for pre-label and score jobs (process-wide)."
    )

    def __post_init__(self) -> None:
        self.skip_intervals  # noqa: B018 (refused at start, not at the first flow job)
        if self.flow_engine != "off":
            try:
                get_engine(self.flow_engine)
            except FlowEngineUnavailable as exc:
                raise ValueError(f"setting flow_engine: {exc}, or off") from None

    @property
    def skip_intervals(self) -> tuple[int, ...]:
        """``flow_skips`` as frame intervals."""
        parts = [p.strip() for p in self.flow_skips.split(",") if p.strip()]
        if not all(p.isdigit() and int(p) >= 2 for p in parts):
            raise ValueError(
                f"setting flow_skips: {self.flow_skips!r} is not a comma-separated list of "
                "frame intervals of 2 or more"
            )
        return tuple(sorted({int(p) for p in parts}))

    @property
    def media_root(self) -> Path:
        return self.media_dir if self.media_dir is not None else self.data_dir / "media"

    @property
    def sqlalchemy_url(self) -> str:
        return self.database_url or f"sqlite:///{(self.data_dir / 'tapvid.sqlite3').resolve()}"

    @classmethod
    def from_env(cls, env: dict[str, str] | None = None, **overrides: object) -> Settings:
        """Settings from ``TAPVID_*`` variables, with ``overrides`` (not None) taking priority."""
        env = dict(os.environ) if env is None else env
        values: dict[str, object] = {}
        for f in fields(cls):
            if overrides.get(f.name) is not None:
                raw = overrides[f.name]
            elif f"TAPVID_{f.name.upper()}" in env:
                raw = env[f"TAPVID_{f.name.upper()}"]
            else:
                continue
            values[f.name] = _convert(f.name, f.type, raw)
        return cls(**values)


def _convert(name: str, type_name: object, raw: object) -> object:
    text = str(type_name)
    try:
        if "Path" in text:
            return Path(str(raw)) if raw not in ("", None) else None
        if text == "int":
            return int(raw)  # type: ignore[arg-type]
        if text == "float":
            return float(raw)  # type: ignore[arg-type]
    except ValueError as exc:
        raise ValueError(f"setting {name}: cannot read {raw!r} as {text}") from exc
    return str(raw)


def describe_settings() -> list[tuple[str, str, object, str]]:
    """``(field, variable, default, help)`` for every setting, for docs and ``--help``."""
    return [
        (f.name, f"TAPVID_{f.name.upper()}", f.default, f.metadata["help"])
        for f in fields(Settings)
    ]


def settings_markdown() -> str:
    """``docs/settings.md``, generated from the table above (a test keeps the file in step)."""
    lines = [
        "# Settings",
        "",
        "Every setting is a `TAPVID_*` environment variable; the CLI's `--data-dir` sets the",
        "data folder. `tapvid-annotator settings --markdown` prints this page.",
        "",
        "| variable | default | what it does |",
        "|---|---|---|",
    ]
    for _, variable, default, help_text in describe_settings():
        shown = f"`{default}`" if default not in (None, "") else "(empty)"
        lines.append(f"| `{variable}` | {shown} | {help_text} |")
    return "\n".join(lines) + "\n"
