"""Jobs on worker processes: flow throughput with 1 and 2 workers, and how long one upload
takes to become ready with its flow.

Each run is a fresh deployment on loopback (``benchmarks/deployment.py``): a new PostgreSQL
database, queues of its own on Redis, ``serve --no-workers`` as the API and W ``worker
--queues ingest,flow --concurrency C`` processes, every process with its own data dir (media
in a folder they all name, or on S3 with ``--media-url s3://BUCKET/PREFIX``). The script
uploads ``--videos`` synthetic videos (``scenes.gentle``, written as H.264 with PyAV by
``scenes.render.write_video``) one after the other through ``POST /api/projects/1/videos``
and polls ``GET /api/videos/{id}`` until every flow is ready. Per video it prints the
upload's own time and the seconds from the start of its upload until its frames are ready
and until its flow is ready; per run, videos and frame pairs per minute from the first
upload to the last flow, and the CPU time the job processes (the workers, or the embedded
``serve``) used per frame pair, from ``/proc``: what a pair costs whatever else the machine
runs. Flow is the default engine (``dis``: DIS MEDIUM up to 720p, FAST above).

``--workers 0`` is the embedded default instead: one ``serve`` on SQLite with the jobs
inside (``TAPVID_WORKERS`` = ``--concurrency`` threads per queue).

    .venv/bin/python benchmarks/flow_throughput.py --videos 6 --frames 120 --size 640x360 \\
        --workers 1,2 --repeats 3
    .venv/bin/python benchmarks/flow_throughput.py --videos 1 --frames 250 --size 1280x720 \\
        --workers 1 --repeats 3
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from contextlib import ExitStack
from pathlib import Path

import httpx
from deployment import (
    LEAD,
    PASSWORD,
    Deployment,
    cpu_between,
    lead_headers,
    load_average,
    postgres_database,
    process_cpu,
    redis_queues,
)

from scenes.gentle import make_video
from scenes.render import write_video

POLL_S = 0.2


def _upload_and_wait(url: str, files: list[Path], timeout: float) -> dict:
    headers = lead_headers(url)
    started, uploaded, ids = [], [], []
    with httpx.Client(base_url=url, headers=headers, timeout=600) as client:
        for path in files:
            start = time.monotonic()
            with path.open("rb") as f:
                response = client.post(
                    "/api/projects/1/videos", files={"file": (path.name, f, "video/mp4")}
                )
            response.raise_for_status()
            started.append(start)
            uploaded.append(time.monotonic() - start)
            ids.append(response.json()["id"])
        ready: dict[int, float] = {}
        flow: dict[int, float] = {}
        deadline = time.monotonic() + timeout
        while len(flow) < len(ids):
            if time.monotonic() > deadline:
                raise RuntimeError(f"flow not ready after {timeout:g} s")
            for vid in ids:
                if vid in flow:
                    continue
                video = client.get(f"/api/videos/{vid}").json()
                now = time.monotonic()
                if video["status"] == "failed" or video["flow_status"] == "failed":
                    raise RuntimeError(f"video {vid} failed: {video['error']}")
                if video["status"] == "ready" and vid not in ready:
                    ready[vid] = now
                if video["flow_status"] == "ready":
                    ready.setdefault(vid, now)
                    flow[vid] = now
            time.sleep(POLL_S)
    return {
        "upload_s": uploaded,
        "ready_s": [ready[v] - s for v, s in zip(ids, started, strict=True)],
        "flow_s": [flow[v] - s for v, s in zip(ids, started, strict=True)],
        "elapsed_s": max(flow.values()) - started[0],
    }


def _run(args: argparse.Namespace, workers: int, files: list[Path]) -> dict:
    with tempfile.TemporaryDirectory() as folder, ExitStack() as stack:
        root = Path(folder)
        if workers == 0:  # the embedded default: SQLite, the jobs inside serve
            deployment = Deployment(root, database_url="", workers=str(args.concurrency))
            stack.callback(deployment.close)
            deployment.cli("user", "add", LEAD, "--role", "lead", "--password", PASSWORD)
            deployment.cli("project", "create", "Bench")
            url = deployment.start_api(no_workers=False)
        else:
            database = stack.enter_context(postgres_database())
            queue = stack.enter_context(redis_queues())
            deployment = Deployment(
                root, database_url=database, queue_name=queue, media_url=args.media_url
            )
            stack.callback(deployment.close)
            deployment.cli("user", "add", LEAD, "--role", "lead", "--password", PASSWORD)
            deployment.cli("project", "create", "Bench")
            url = deployment.start_api()
            deployment.start_workers(workers, queues="ingest,flow", concurrency=args.concurrency)
        jobs = deployment.pids("serve" if workers == 0 else "worker")
        load, before = load_average(), process_cpu(jobs)
        result = _upload_and_wait(url, files, args.timeout)
        result["cpu_s"] = cpu_between(before, process_cpu(jobs))
        result["load"] = f"{load} -> {load_average()}"
        return result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--videos", type=int, default=6)
    parser.add_argument("--frames", type=int, default=120)
    parser.add_argument("--size", default="640x360", help="WIDTHxHEIGHT (even numbers)")
    parser.add_argument("--workers", default="1,2", help="worker processes per run; 0: embedded")
    parser.add_argument("--concurrency", type=int, default=1, help="worker --concurrency")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--media-url", default="", help="s3://BUCKET/PREFIX (else a folder)")
    parser.add_argument("--timeout", type=float, default=1800.0)
    args = parser.parse_args()
    width, height = (int(x) for x in args.size.lower().split("x"))
    counts = [int(w) for w in args.workers.split(",")]

    with tempfile.TemporaryDirectory() as folder:
        files = []
        start = time.monotonic()
        for i in range(args.videos):
            path = Path(folder) / f"scene{i}.mp4"
            write_video(
                make_video(seed=100 + i, n_frames=args.frames, height=height, width=width), path
            )
            files.append(path)
        print(
            f"{args.videos} videos of {args.frames} frames, {width}x{height}, written in "
            f"{time.monotonic() - start:.0f} s; media: {args.media_url or 'a shared folder'}"
        )
        pairs = args.videos * (args.frames - 1)
        runs: dict[int, list[dict]] = {w: [] for w in counts}
        print(
            f"{'workers':>7s} {'run':>3s} {'elapsed s':>9s} {'videos/min':>10s} "
            f"{'pairs/s':>7s} {'upload s':>8s} {'ready s':>7s} {'flow s':>7s} "
            f"{'CPU ms/pair':>11s}  load"
        )
        for repeat in range(args.repeats):
            for w in counts:  # alternate, so that a noisy minute does not hit one count only
                r = _run(args, w, files)
                runs[w].append(r)
                print(
                    f"{w:7d} {repeat + 1:3d} {r['elapsed_s']:9.1f} "
                    f"{60 * args.videos / r['elapsed_s']:10.2f} {pairs / r['elapsed_s']:7.1f} "
                    f"{statistics.median(r['upload_s']):8.2f} "
                    f"{statistics.median(r['ready_s']):7.1f} "
                    f"{statistics.median(r['flow_s']):7.1f} "
                    f"{1000 * r['cpu_s'] / pairs:11.1f}  {r['load']}",
                    flush=True,
                )
        print("medians over the runs (upload, ready and flow: per video, from its upload)")
        for w, rs in runs.items():
            elapsed = statistics.median(r["elapsed_s"] for r in rs)
            every = [(k, [x for r in rs for x in r[k]]) for k in ("upload_s", "ready_s", "flow_s")]
            cells = " ".join(f"{k[:-2]} {statistics.median(v):.1f} s" for k, v in every)
            cpu = 1000 * statistics.median(r["cpu_s"] for r in rs) / pairs
            print(
                f"  {w} worker(s): {elapsed:.1f} s, {60 * args.videos / elapsed:.2f} videos/min, "
                f"{pairs / elapsed:.1f} pairs/s; {cells}; CPU {cpu:.1f} ms/pair"
            )


if __name__ == "__main__":
    main()
