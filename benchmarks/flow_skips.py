"""What storing skips costs at ingest: flow time and bytes per frame with each set of skip
intervals (``TAPVID_FLOW_SKIPS``), against the video's own flow alone, in the same run.

The real pipeline (``compute_video_flow`` into a ``FlowStore``, the default engine) on the
first frames of Debian's ``opencv-doc`` clips (``vtest.avi`` 768x576 walking people,
``Megamind.avi`` 720x528 animation; fetched by ``benchmarks/opencv_doc.py``) and on synthetic
1080p video (``scenes.gentle``). Prints, per clip and set of intervals, wall and CPU seconds
and stored MB per frame of a 250-frame video (every interval's pairs in both directions,
measured per pair and projected to that video's pairs), the ratio to no skips, and the
totals for that video. What the skips buy is measured by
``benchmarks/real_clips.py`` (``--chaining``, and its pre-label and one-click rows).

    .venv/bin/python benchmarks/flow_skips.py                  # about 5 minutes on two cores
    .venv/bin/python benchmarks/flow_skips.py --frames 40 --sets "" 16 4,16
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

import numpy as np
from opencv_doc import decoded, examples

from opticalflow.engines import DEFAULT_ENGINE, compute_video_flow, get_engine
from opticalflow.store import FlowStore
from scenes.gentle import make_video

FULL_FRAMES = 250


def ingest(frames: list[np.ndarray], skips: tuple[int, ...]) -> tuple[float, float, int]:
    """Wall seconds, CPU seconds and stored bytes of the flow of ``frames`` with ``skips``."""
    height, width = frames[0].shape[:2]
    with tempfile.TemporaryDirectory() as tmp:
        store = FlowStore.create(Path(tmp) / "f.zarr", len(frames) - 1, height, width, skips=skips)
        wall, cpu = time.perf_counter(), time.process_time()
        compute_video_flow(frames, get_engine(DEFAULT_ENGINE), store)
        wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
        return wall, cpu, store.nbytes_stored()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--frames", type=int, default=60, help="frames per clip (> 16)")
    parser.add_argument("--sets", nargs="+", default=["", "16", "4,16"], help="skip intervals")
    args = parser.parse_args()
    print(f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} CPUs, {DEFAULT_ENGINE}")
    data = examples()
    clips = {
        "vtest.avi": list(decoded(data / "vtest.avi", 0, args.frames - 1)),
        "Megamind.avi": list(decoded(data / "Megamind.avi", 0, args.frames - 1)),
        "synthetic 1080p": list(
            make_video(2, n_frames=args.frames, height=1080, width=1920).frames
        ),
    }
    print(
        f"{'clip':<16} {'skips':<6} {'s/frame':>8} {'cpu/frame':>9} {'MB/frame':>9} "
        f"{'x time':>7} {'x MB':>6} {'250 fr: s':>10} {'GB':>6}"
    )
    for name, frames in clips.items():
        base = None
        for text in args.sets:
            skips = tuple(int(k) for k in text.split(",") if k)
            wall, cpu, size = ingest(frames, skips)
            # per frame of a 250-frame video: each interval k has 250 - k pairs there
            pairs = sum(len(frames) - k for k in (1, *skips))
            full = sum(FULL_FRAMES - k for k in (1, *skips))
            per = np.array([wall, cpu, size]) / pairs * full / FULL_FRAMES
            base = per if base is None else base
            print(
                f"{name:<16} {text or '-':<6} {per[0]:8.3f} {per[1]:9.3f} {per[2] / 1e6:9.3f} "
                f"{per[0] / base[0]:7.2f} {per[2] / base[2]:6.2f} "
                f"{per[0] * FULL_FRAMES:10.1f} {per[2] * FULL_FRAMES / 1e9:6.3f}",
                flush=True,
            )


if __name__ == "__main__":
    main()
