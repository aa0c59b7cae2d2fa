"""Do the reviewers' scores find mistakes? Correct and wrong tracks through the real service.

Held-out synthetic scenes, ``--scenes hard`` (``scenes.hard``, evaluation seeds; 4 videos x
100 frames at 640x360 by default) or ``--scenes gentle`` (``scenes.gentle``; 4 x 120 at
256x256), are encoded as H.264 and uploaded to a served instance
(``simulated_annotator.Service``); the server decodes them and computes its flow. Per video,
``--tracks`` true tracks are saved through ``POST /api/videos/{vid}/tracks`` (a keyframe on
every visible frame, ``ENTER`` ... ``MOVE`` ... ``EXIT`` per visible stretch, ``linear``, so
the stored dense track is the truth), every other one with one injected error, the kinds in
turn, each on a track that admits it:

- ``drift``: a smooth bump (``sin^2``) of 4-20 px at 256x256 over 10-30 frames of a
  visible stretch, in a random direction (what the assist does between two clicks when the
  flow slides off the point);
- ``jump``: from a frame inside a visible stretch, for 10-25 frames (or to the stretch's
  end), the track follows a neighbouring point instead, 6-16 px away at 256x256 (a click on
  the wrong point, then the assist follows that one);
- ``missed occlusion``: a stretch where the point is hidden behind something, between two
  visible ones, marked visible along the point's true (hidden) path;
- ``late enter``: a visible stretch's ``ENTER`` 3-10 frames late (those frames marked
  occluded).

All tracks are submitted (``POST /api/tracks/{id}/submit``), which queues the service's
``score`` job; the benchmark waits for ``GET /api/tracks/{id}/score``. It prints, per error
kind and overall, the ROC AUC of the track score for "has an error" (the erroneous tracks of
that kind against every correct track) and the share of errors found among the track's 5
most suspicious frames (``suspicious_frames[:5]``; an error is found when one of them is a
frame where the wrong track is 2 px or more off the truth at 256x256, or where its
visibility is wrong).

    .venv/bin/python benchmarks/score_eval.py                    # hard, 4 x 16 tracks
    .venv/bin/python benchmarks/score_eval.py --scenes gentle
"""

from __future__ import annotations

import argparse
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from scipy.stats import rankdata
from simulated_annotator import DEFAULTS, Service, make_scene, visible_runs

from scenes.codecs import write_video

KINDS = ("drift", "jump", "missed occlusion", "late enter")
TOP = 5  # the most suspicious frames a reviewer looks at
OFF_PX = 2.0  # at 256x256: a frame of a wrong track at least this far off is an error frame


@dataclass
class Case:
    """One saved track: its injected error (``kind`` ``None`` for a correct track), the
    frames the error touches and, once scored, the service's score and suspicious frames."""

    video_id: int
    track_id: int
    kind: str | None
    error_frames: set[int]
    score: float = float("nan")
    suspicious: tuple[int, ...] = ()


def keyframes(points: np.ndarray, occluded: np.ndarray) -> list[dict[str, Any]]:
    """A keyframe on every visible frame: ``ENTER``, ``MOVE`` ..., ``EXIT`` per stretch."""
    out = []
    for start, end in visible_runs(occluded):
        for t in range(start, end + 1):
            kind = "ENTER" if t == start else "EXIT" if t == end else "MOVE"
            out.append({"t": t, "x": float(points[t, 0]), "y": float(points[t, 1]), "kind": kind})
        if start == end:
            out.append({**out[-1], "kind": "EXIT"})
    return out


def inside(points: np.ndarray, width: int, height: int) -> np.ndarray:
    """``[T]``: the point lies within the image (a keyframe may be placed there)."""
    return (
        (points[:, 0] >= 0)
        & (points[:, 0] <= width)
        & (points[:, 1] >= 0)
        & (points[:, 1] <= height)
    )


def inject(
    kind: str,
    video: Any,
    points: np.ndarray,
    occluded: np.ndarray,
    rng: np.random.Generator,
    scale: np.ndarray,
) -> tuple[np.ndarray, np.ndarray] | None:
    """``kind`` of error injected into a true track (``points`` ``[T, 2]``, ``occluded``
    ``[T]``): the wrong track's points and occlusion, or ``None`` when the track admits no
    such error."""
    points, occluded = points.copy(), occluded.copy()
    width, height = video.width, video.height
    runs = visible_runs(occluded)
    if kind == "drift":
        runs = [(a, b) for a, b in runs if b - a + 1 >= 12]
        if not runs:
            return None
        a, b = runs[rng.integers(len(runs))]
        length = int(rng.integers(10, min(30, b - a + 1) + 1))
        start = int(rng.integers(a, b - length + 2))
        theta = rng.uniform(0, 2 * np.pi)
        amplitude = rng.uniform(4.0, 20.0) / scale * np.array([np.cos(theta), np.sin(theta)])
        bump = np.sin(np.pi * (np.arange(length) + 1) / (length + 1)) ** 2
        points[start : start + length] += bump[:, None] * amplitude
        points[:, 0] = points[:, 0].clip(0, width)
        points[:, 1] = points[:, 1].clip(0, height)
        return points, occluded
    if kind == "jump":
        runs = [(a, b) for a, b in runs if b - a + 1 >= 12]
        if not runs:
            return None
        a, b = runs[rng.integers(len(runs))]
        start = int(rng.integers(a + 1, b - 9))
        theta, distance = rng.uniform(0, 2 * np.pi), rng.uniform(6.0, 16.0)
        query = points[start] + distance / scale * np.array([np.cos(theta), np.sin(theta)])
        if not inside(query[None], width, height)[0]:
            return None
        other, other_occluded = video.tracks(np.array([[start, *query]]))
        other, other_occluded = other[0], other_occluded[0]
        end = start + int(rng.integers(10, 26))
        stop = start
        while stop < min(end, b + 1) and not other_occluded[stop]:
            stop += 1
        if stop - start < 10:
            return None  # the neighbour is hidden too soon to be followed for long
        points[start:stop] = other[start:stop]
        return points, occluded
    if kind == "missed occlusion":
        hidden = [
            (b1 + 1, a2 - 1)
            for (_, b1), (a2, _) in zip(runs, runs[1:], strict=False)
            if inside(points[b1 + 1 : a2], width, height).all()
        ]
        if not hidden:
            return None
        a, b = hidden[rng.integers(len(hidden))]
        occluded[a : b + 1] = False
        return points, occluded
    assert kind == "late enter"
    runs = [(a, b) for a, b in runs if b - a + 1 >= 8]
    if not runs:
        return None
    a, b = runs[rng.integers(len(runs))]
    delay = int(rng.integers(3, min(10, b - a - 4) + 1))
    occluded[a : a + delay] = True
    return points, occluded


def error_frames(
    truth: np.ndarray,
    truth_occluded: np.ndarray,
    points: np.ndarray,
    occluded: np.ndarray,
    scale: np.ndarray,
) -> set[int]:
    """Frames where a wrong track differs from the truth: visibility, or ``OFF_PX`` or more
    at 256x256 where both see the point."""
    wrong = occluded != truth_occluded
    both = ~occluded & ~truth_occluded
    off = np.hypot(*((points - truth) * scale).T) >= OFF_PX
    return {int(t) for t in np.flatnonzero(wrong | (both & off))}


def roc_auc(positive: list[float], negative: list[float]) -> float:
    """The probability that a random positive scores above a random negative (ties half)."""
    if not positive or not negative:
        return float("nan")
    ranks = rankdata(np.concatenate([positive, negative]))
    n1, n0 = len(positive), len(negative)
    return float((ranks[:n1].sum() - n1 * (n1 + 1) / 2) / (n1 * n0))


def wait_scores(service: Service, cases: list[Case], timeout: float) -> None:
    """Poll every case's score until all are there (the service's ``score`` jobs)."""
    deadline = time.monotonic() + timeout
    waiting = list(cases)
    while waiting:
        case = waiting[0]
        response = service.client.get(f"/api/tracks/{case.track_id}/score")
        if response.status_code == 200:
            body = response.json()
            case.score, case.suspicious = body["score"], tuple(body["suspicious_frames"])
            waiting.pop(0)
            continue
        if response.status_code != 404:
            response.raise_for_status()
        if time.monotonic() > deadline:
            raise TimeoutError(f"{len(waiting)} tracks were not scored in {timeout:g} s")
        time.sleep(0.5)


def save_and_submit(
    service: Service,
    video_id: int,
    video: Any,
    n_tracks: int,
    rng: np.random.Generator,
    scale: np.ndarray,
) -> list[Case]:
    """``n_tracks`` tracks of the video, every other one wrong, saved and submitted."""
    truth = video.sample_tracks(4 * n_tracks, rng)
    candidates = list(range(len(truth.points)))
    cases = []
    for i in range(n_tracks):
        kind = KINDS[(i // 2) % len(KINDS)] if i % 2 else None
        while candidates:
            n = candidates.pop(0)
            points, occluded = truth.points[n], truth.occluded[n]
            if occluded.all() or not inside(points[~occluded], video.width, video.height).all():
                continue
            wrong = (
                (points, occluded)
                if kind is None
                else inject(kind, video, points, occluded, rng, scale)
            )
            if wrong is not None:
                break
        else:
            raise RuntimeError(f"no sampled track admits a {kind} error: sample more")
        points_out, occluded_out = wrong
        frames = set() if kind is None else error_frames(points, occluded, *wrong, scale)
        if kind is not None and not frames:
            raise AssertionError(f"the injected {kind} changed nothing")
        created = service.client.post(
            f"/api/videos/{video_id}/tracks",
            json={"keyframes": keyframes(points_out, occluded_out), "interpolation": "linear"},
        )
        created.raise_for_status()
        track = created.json()
        assert track["occluded"] == occluded_out.tolist(), "the stored track is not the saved one"
        service.client.post(f"/api/tracks/{track['id']}/submit").raise_for_status()
        cases.append(Case(video_id, track["id"], kind, frames))
    return cases


def report(cases: list[Case]) -> None:
    correct = [c.score for c in cases if c.kind is None]
    print(f"\n{'error':18} {'tracks':>6} {'ROC AUC':>8} {'in top 5':>9} {'median score':>12}")
    print(f"{'none (correct)':18} {len(correct):6d} {'':>8} {'':>9} {np.median(correct):12.3f}")
    for kind in (*KINDS, None):
        chosen = [c for c in cases if c.kind is not None and (kind is None or c.kind == kind)]
        if not chosen:
            continue
        found = np.mean([bool(set(c.suspicious[:TOP]) & c.error_frames) for c in chosen])
        auc = roc_auc([c.score for c in chosen], correct)
        median = np.median([c.score for c in chosen])
        name = kind if kind is not None else "all errors"
        print(f"{name:18} {len(chosen):6d} {auc:8.3f} {found:9.1%} {median:12.3f}")
    print(
        "\n'ROC AUC': of the track score, the tracks with that error against every correct "
        f"track (target >= 0.9); 'in top {TOP}': share of errors with one of their frames "
        f"among the track's {TOP} most suspicious frames (target >= 80 %)"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--scenes", choices=sorted(DEFAULTS), default="hard")
    parser.add_argument("--videos", type=int, default=4)
    parser.add_argument("--tracks", type=int, default=16, help="tracks per video, half wrong")
    parser.add_argument("--frames", type=int, default=None, help="default: 120 gentle, 100 hard")
    parser.add_argument("--width", type=int, default=None, help="default: 256 gentle, 640 hard")
    parser.add_argument("--height", type=int, default=None, help="default: 256 gentle, 360 hard")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--timeout", type=float, default=1800, help="seconds to wait for scores")
    args = parser.parse_args()
    _, n_frames, width, height = (
        given if given is not None else default
        for given, default in zip(
            (None, args.frames, args.width, args.height), DEFAULTS[args.scenes], strict=True
        )
    )
    scale = np.array([256 / width, 256 / height])
    print(
        f"{args.scenes} scenes: {args.videos} videos x {args.tracks} tracks (half with an "
        f"error), {n_frames} frames of {width}x{height}, uploaded as H.264"
    )
    rng = np.random.default_rng(args.seed)
    cases: list[Case] = []
    with tempfile.TemporaryDirectory() as tmp:
        service = Service(Path(tmp) / "data")
        try:
            for v in range(args.videos):
                video = make_scene(args.scenes, args.seed + v, n_frames, width, height)
                began = time.perf_counter()
                path = write_video(video.iter_frames(), Path(tmp) / f"video{v}", "h264")
                stored = service.upload(path)
                ingested = time.perf_counter() - began
                cases += save_and_submit(service, stored["id"], video, args.tracks, rng, scale)
                print(f"video {v}: uploaded, frames and flow in {ingested:.0f} s", flush=True)
            began = time.perf_counter()
            wait_scores(service, cases, args.timeout)
            waited = time.perf_counter() - began
            print(f"{len(cases)} tracks scored {waited:.0f} s after the last submit")
        finally:
            service.close()
    report(cases)


if __name__ == "__main__":
    main()
