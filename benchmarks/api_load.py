"""Load benchmark: N simulated annotators saving tracks against the real server.

Starts ``tapvid-annotator serve`` as a separate process (loopback only) on SQLite and on
PostgreSQL, gives each simulated annotator its own user and track, and has each save an edit
every ``--interval`` seconds (with jitter) for ``--duration`` seconds, always based on the
revision it last saw. Then it reads every track back and counts lost writes (the stored
revision or keyframes differ from the annotator's last successful save) and conflicts
(409s, which should be zero when everyone edits their own track). Prints requests/s and
p50/p99 latency of the saves per database, and separately how long it took all annotators to
log in and open their track at the same moment (the saves start after that), and the CPU
time per save of the serving processes and of the database's backends in the saving phase
(from ``/proc``: what a save costs whatever else the machine runs).
``--processes N`` serves PostgreSQL with ``serve --processes N``. The load
generator runs on the same machine as the server. Flow is switched off, so this measures the
API and storage path (saves interpolate linearly), not the assist's compute.

On PostgreSQL every command and the server get a data dir of their own
(``benchmarks/deployment.py``), sharing the media through a folder, or through S3 with
``--media-url s3://BUCKET/PREFIX`` (``TAPVID_S3_ENDPOINT_URL`` and ``AWS_*`` from the
environment).

    .venv/bin/python benchmarks/api_load.py --annotators 100 --interval 2 --duration 30
    .venv/bin/python benchmarks/api_load.py --annotators 300 --databases postgresql \
        --processes 2 --media-url s3://tapvid-bench/media
"""

from __future__ import annotations

import argparse
import asyncio
import random
import statistics
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import httpx
from deployment import (
    LEAD,
    PASSWORD,
    Deployment,
    cpu_between,
    lead_headers,
    postgres_backends,
    postgres_database,
    process_cpu,
)

from scenes.gentle import make_video
from scenes.render import write_video


async def _start_annotator(client: httpx.AsyncClient, i: int, video: dict) -> dict:
    """Log annotator ``i`` in and create its track; return its state for the load phase."""
    response = await client.post(
        "/api/auth/login", json={"username": f"a{i}", "password": PASSWORD}
    )
    if response.status_code != 200:
        raise RuntimeError(f"login of a{i}: {response.status_code} {response.text[:300]}")
    headers = {"Authorization": f"Bearer {response.json()['token']}"}
    rng = random.Random(i)
    keyframes = [
        {
            "t": 0,
            "x": rng.uniform(0, video["width"]),
            "y": rng.uniform(0, video["height"]),
            "kind": "ENTER",
        }
    ]
    response = await client.post(
        f"/api/videos/{video['id']}/tracks", json={"keyframes": keyframes}, headers=headers
    )
    response.raise_for_status()
    track = response.json()
    return {
        "headers": headers,
        "rng": rng,
        "keyframes": keyframes,
        "track": track["id"],
        "revision": track["revision"],
    }


async def _annotator(
    client: httpx.AsyncClient, me: dict, video: dict, interval: float, until: float, stats: dict
) -> None:
    """Save an edit of my own track every ``interval`` s (with jitter) until ``until``."""
    rng, keyframes = me["rng"], me["keyframes"]
    w, h, n = video["width"], video["height"], video["n_frames"]
    await asyncio.sleep(rng.uniform(0, interval))
    while time.monotonic() < until:
        t = rng.randrange(1, n)
        keyframes = [k for k in keyframes if k["t"] != t] + [
            {"t": t, "x": rng.uniform(0, w), "y": rng.uniform(0, h), "kind": "MOVE"}
        ]
        keyframes.sort(key=lambda k: k["t"])
        body = {"base_revision": me["revision"], "keyframes": keyframes}
        start = time.perf_counter()
        try:
            response = await client.put(
                f"/api/tracks/{me['track']}", json=body, headers=me["headers"]
            )
        except httpx.TransportError:  # count it, then resync as the web client would
            stats["errors"] += 1
            stored = await client.get(f"/api/tracks/{me['track']}", headers=me["headers"])
            me["revision"], keyframes = stored.json()["revision"], stored.json()["keyframes"]
            continue
        stats["latency"].append(time.perf_counter() - start)
        if response.status_code == 200:
            me["revision"] = response.json()["revision"]
            stats["saved"] += 1
        elif response.status_code == 409:
            stats["conflicts"] += 1
        else:
            stats["errors"] += 1
        await asyncio.sleep(max(0.0, interval * rng.uniform(0.8, 1.2)))
    stats["expected"][me["track"]] = (me["revision"], keyframes)


async def _load(
    url: str, video: dict, args: argparse.Namespace, cpu: Callable[[], dict[str, dict]]
) -> dict:
    """The login burst, then the saving phase, whose CPU time ``cpu`` readings bracket."""
    stats: dict = {"latency": [], "saved": 0, "conflicts": 0, "errors": 0, "expected": {}}
    limits = httpx.Limits(max_connections=args.annotators + 10)
    async with httpx.AsyncClient(base_url=url, timeout=30, limits=limits) as client:
        start = time.monotonic()  # everyone logs in and opens a track at once
        annotators = await asyncio.gather(
            *(_start_annotator(client, i, video) for i in range(args.annotators))
        )
        stats["warmup"] = time.monotonic() - start
        before = cpu()
        start = time.monotonic()
        until = start + args.duration
        await asyncio.gather(
            *(_annotator(client, me, video, args.interval, until, stats) for me in annotators)
        )
        elapsed = time.monotonic() - start
        after = cpu()
        stats["cpu_s"] = {k: cpu_between(before[k], after[k]) for k in after}
        token = (
            await client.post("/api/auth/login", json={"username": LEAD, "password": PASSWORD})
        ).json()["token"]
        lost = 0
        for track_id, (revision, keyframes) in stats["expected"].items():
            stored = (
                await client.get(
                    f"/api/tracks/{track_id}", headers={"Authorization": f"Bearer {token}"}
                )
            ).json()
            if stored["revision"] != revision or [
                (k["t"], round(k["x"], 6), round(k["y"], 6)) for k in stored["keyframes"]
            ] != [(k["t"], round(k["x"], 6), round(k["y"], 6)) for k in keyframes]:
                lost += 1
    stats["lost"] = lost
    stats["elapsed"] = elapsed
    return stats


def _bench(db_name: str, database_url: str, args: argparse.Namespace, video_path: Path) -> dict:
    with tempfile.TemporaryDirectory() as folder:
        # The storage and API path alone: without flow every save interpolates linearly.
        # What the assist's solve costs per save is benchmarks/assist_speed.py's business.
        # Every annotator logs in from this one address, which the login throttle counts
        # together (each attempt counts until it succeeds): give the address room for all.
        deployment = Deployment(
            Path(folder),
            database_url=database_url,
            media_url=args.media_url,
            flow_engine="off",
            login_free_failures=str(max(5, args.annotators)),
        )
        deployment.cli("user", "add", LEAD, "--role", "lead", "--password", PASSWORD)
        deployment.cli("project", "create", "Load")
        deployment.cli("video", "add", "--project", "1", str(video_path))
        processes = args.processes if db_name == "postgresql" else 1  # SQLite: one writer
        try:
            url = deployment.start_api(processes=processes, no_workers=False)
            headers = lead_headers(url)
            for i in range(args.annotators):
                httpx.post(
                    f"{url}/api/users",
                    json={"username": f"a{i}", "password": PASSWORD, "role": "annotator"},
                    headers=headers,
                ).raise_for_status()
                httpx.post(  # a member of the project, as annotator
                    f"{url}/api/projects/1/members",
                    json={"username": f"a{i}", "role": "annotator"},
                    headers=headers,
                ).raise_for_status()
            video = httpx.get(f"{url}/api/videos/1", headers=headers).json()

            def cpu() -> dict[str, dict]:  # the servers, and the database's backends
                return {
                    "api": process_cpu(deployment.pids("serve")),
                    "db": process_cpu(postgres_backends(database_url) if database_url else []),
                }

            stats = asyncio.run(_load(url, video, args, cpu))
        finally:
            deployment.close()
    latency = sorted(stats["latency"])
    return {
        "database": f"{db_name} x{processes}" if processes > 1 else db_name,
        "requests": len(latency),
        "rps": len(latency) / stats["elapsed"],
        "p50_ms": 1000 * statistics.median(latency),
        "p99_ms": 1000 * latency[min(len(latency) - 1, int(0.99 * len(latency)))],
        "saved": stats["saved"],
        "conflicts": stats["conflicts"],
        "errors": stats["errors"],
        "lost": stats["lost"],
        "warmup_s": stats["warmup"],
        "api_ms": 1000 * stats["cpu_s"]["api"] / max(1, len(latency)),
        "db_ms": 1000 * stats["cpu_s"]["db"] / max(1, len(latency)),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--annotators", type=int, default=100)
    parser.add_argument("--interval", type=float, default=2.0, help="seconds between saves")
    parser.add_argument("--duration", type=float, default=30.0, help="seconds of load")
    parser.add_argument("--frames", type=int, default=250, help="length of the test video")
    parser.add_argument("--databases", default="sqlite,postgresql")
    parser.add_argument(
        "--processes",
        type=int,
        default=1,
        help="serving processes for PostgreSQL (serve --processes)",
    )
    parser.add_argument("--media-url", default="", help="s3://BUCKET/PREFIX (else a folder)")
    args = parser.parse_args()
    results = []
    with tempfile.TemporaryDirectory() as folder:
        video_path = Path(folder) / "load.mp4"
        write_video(make_video(seed=1, n_frames=args.frames, height=256, width=256), video_path)
        for name in args.databases.split(","):
            if name == "sqlite":
                results.append(_bench("sqlite", "", args, video_path))
                continue
            with postgres_database() as database_url:
                results.append(_bench("postgresql", database_url, args, video_path))
    print(
        f"{args.annotators} annotators, one save each every {args.interval:g} s, "
        f"{args.duration:g} s, {args.frames}-frame video; media: "
        f"{args.media_url or 'a folder'}"
    )
    print(
        f"{'database':13s} {'requests':>8s} {'req/s':>7s} {'p50 ms':>7s} {'p99 ms':>7s} "
        f"{'saved':>6s} {'409s':>5s} {'errors':>6s} {'lost':>5s} {'burst s':>7s} "
        f"{'API CPU ms/save':>15s} {'DB CPU ms/save':>14s}"
    )
    for r in results:
        print(
            f"{r['database']:13s} {r['requests']:8d} {r['rps']:7.1f} {r['p50_ms']:7.1f} "
            f"{r['p99_ms']:7.1f} {r['saved']:6d} {r['conflicts']:5d} {r['errors']:6d} "
            f"{r['lost']:5d} {r['warmup_s']:7.2f} "
            f"{r['api_ms']:15.2f} {r['db_ms']:14.2f}"
        )


if __name__ == "__main__":
    main()
