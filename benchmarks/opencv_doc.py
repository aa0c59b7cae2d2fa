"""Debian's ``opencv-doc`` example clips (``vtest.avi``, ``Megamind.avi``, ``tree.avi``, ...),
fetched once with ``apt-get download`` and ``dpkg -x`` into ``build/opencv-doc/`` (not
committed: the clips are OpenCV's, only our labels of them are in the repository), and
their frames decoded as the server decodes them."""

from __future__ import annotations

import subprocess
from pathlib import Path

import cv2
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
CACHE = ROOT / "build" / "opencv-doc"
DATA = "x/usr/share/doc/opencv-doc/examples/data"


def examples() -> Path:
    """The package's ``examples/data`` folder, downloaded and unpacked on the first call."""
    if not (CACHE / DATA).is_dir():
        CACHE.mkdir(parents=True, exist_ok=True)
        subprocess.run(["apt-get", "download", "opencv-doc"], cwd=CACHE, check=True)
        deb = next(CACHE.glob("opencv-doc_*.deb"))
        subprocess.run(["dpkg", "-x", str(deb), str(CACHE / "x")], check=True)
    return CACHE / DATA


def decoded(path: Path, t0: int, t1: int) -> np.ndarray:
    """Frames ``t0 .. t1`` of the clip, RGB (OpenCV's decode, which matches the server's)."""
    capture = cv2.VideoCapture(str(path))
    frames = []
    for t in range(t1 + 1):
        ok, frame = capture.read()
        if not ok:
            raise RuntimeError(f"{path.name} has no frame {t}")
        if t >= t0:
            frames.append(cv2.cvtColor(frame, cv2.COLOR_BGR2RGB))
    capture.release()
    return np.stack(frames)
