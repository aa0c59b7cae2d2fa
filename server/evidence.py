"""Per-frame evidence against an annotated track: where the flow and the look of the frames
disagree with what the annotation says, for the reviewers' score (``services.scores``).

An annotation is a dense track, ``points`` ``[T, 2]`` (image pixels, NaN where occluded) and
``occluded`` ``[T]``. Two kinds of evidence, per frame, distances in pixels at 256x256 (x
scaled by 256/W, y by 256/H, as TAP-Vid measures):

- **position** (:func:`chain_offsets`): every visible annotated frame is chained along the
  flow up to :data:`WINDOW` frames both ways (:func:`chain_all`), each step checked against
  the reverse flow where it lands (``opticalflow.chains``'s forward-backward test, as the
  assist's hints and the two-stage tracker check it); a chain that fails it or leaves the
  image stops. Where the annotation is right on two frames, the chain from one lands on
  the other up to the flow's error; where a frame is wrong (a drift, a jump onto another
  point, a point marked visible on the thing covering it) the chains from the right frames
  miss it by the error. The offset of a frame is how far the annotation is from where the
  chains that reach it from *trusted* frames put it: their landing points fitted as a
  line in the chain's length (signed, frames), taken at length 0, so that a small bias
  of the flow, which grows with every step, is not read as an offset where the chains
  all come from one side (near a visible stretch's ends); the median where fewer than
  three chains arrive. The track is first cut into :func:`pieces` where one-frame chains
  miss by :data:`BREAK_PX`, and the largest piece of each visible stretch, with the
  pieces that agree with it, is trusted, so that a stretch that jumped onto another
  point is measured against the rest and not the rest against it.
- **visibility** (:func:`hidden_but_seen`): on the occluded frames next to a visible
  stretch, for how many frames the flow carries the point on into the occluded stretch
  consistently (each step back within :data:`SEEN_FB_PX`) while its patch still looks
  like the visible end's and the frames' before it (``1 - ZNCC``, zero-mean normalised
  cross-correlation, under :data:`LOOK` and :data:`LOOK_DEEP`, so lighting gain and
  offset do not count): an ``ENTER`` too late, an ``EXIT`` too early.

Tried on ``benchmarks/score_eval.py``'s hard scenes (``--seed 100``) and left out: a
frame's patch against the patches of the frames around it (correct tracks of the hard
scenes change their look as much, turning and blurring, as a point marked visible on its
occluder), and the look of a patch carried along the flow (the chains into a missed
occlusion mostly end at its edge, so the carried look compares the occluder with itself).

:func:`frame_evidence` computes both for one track.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np

from opticalflow.chains import FB_ABSOLUTE_PX2, FB_RELATIVE
from opticalflow.fields import sample_flow

SIZE = 256  # the frames' side: distances are measured at SIZE x SIZE, as TAP-Vid's
WINDOW = 12  # frames a point is chained both ways from every annotated frame
PATCH = 9  # side of the appearance patch, pixels at 256x256
BREAK_PX = 3.0  # px at 256x256: one-frame chains missing by this much cut a track
LOOK = 0.2  # 1 - ZNCC under which a patch still looks like the same point
DEEP = 2  # visible frames before a stretch's end whose look a hidden-but-seen point keeps
LOOK_DEEP = 0.4  # 1 - ZNCC against those, under which it still looks like them
SEEN_FB_PX = 0.3  # px at 256x256: a hidden-but-seen point's steps come back this close


@dataclass(frozen=True)
class Evidence:
    """Per frame ``[T]``: ``points`` the annotation (image pixels ``[T, 2]``, NaN where
    occluded); ``offset`` px at 256x256, how far the annotation is from where the flow from
    the trusted frames puts the point (visible frames two or more chains reach; NaN
    elsewhere), ``reach`` how many chains reached the frame, ``chained`` where they put it
    (image pixels ``[T, 2]``, the median, NaN unless reached); ``seen`` on the occluded frames
    that the flow carries the point into from a visible stretch's end, consistently and
    keeping its look, for how many frames it carries it so (0 elsewhere)."""

    points: np.ndarray
    offset: np.ndarray
    reach: np.ndarray
    seen: np.ndarray
    chained: np.ndarray


@dataclass(frozen=True)
class Chains:
    """Chains from every frame: ``points`` ``[T, 2 * window + 1, 2]`` image pixels, where the
    point of frame ``s`` is on frame ``s + k - window`` (column ``k``), and ``alive`` the
    same shape without the last axis: the chain got there consistently, inside the image;
    ``residual`` ``[T, 2 * window + 1, 2]`` image pixels, ``w + w'`` of the step into that
    frame (the forward-backward check's error; 0 on the start frame, NaN where not stepped).
    """

    points: np.ndarray
    alive: np.ndarray
    residual: np.ndarray
    window: int


def chain_all(flow: Any, points: np.ndarray, starts: np.ndarray, window: int) -> Chains:
    """Chain the point of every frame in ``starts`` (``[T]`` bool, ``points`` ``[T, 2]``)
    along ``flow`` (``forward``/``backward`` ``[T-1, H, W, 2]``) up to ``window`` frames both
    ways, each step checked against the reverse flow where it lands (as
    ``opticalflow.chains.chain_flow``). One window read of each flow field per frame pair and
    direction, covering every chain crossing that pair."""
    n = len(points)
    height, width = flow.forward.shape[1], flow.forward.shape[2]
    out = np.full((n, 2 * window + 1, 2), np.nan)
    alive = np.zeros((n, 2 * window + 1), bool)
    residual = np.full_like(out, np.nan)
    residual[starts, window] = 0.0
    out[starts, window] = points[starts]
    alive[starts, window] = True
    for delta, ahead, behind in (
        (1, flow.forward, flow.backward),
        (-1, flow.backward, flow.forward),
    ):
        pairs = range(n - 1) if delta == 1 else range(n - 2, -1, -1)
        for pair in pairs:
            here = pair if delta == 1 else pair + 1  # the frame the step leaves
            k = np.arange(window)  # steps already taken
            s = here - delta * k
            col = window + delta * k
            ok = (s >= 0) & (s < n)
            s, col = s[ok], col[ok]
            go = alive[s, col]
            s, col = s[go], col[go]
            if len(s) == 0:
                continue
            start = out[s, col]
            step = sample_flow(ahead, pair, start)
            end = start + step
            back = sample_flow(behind, pair, end)
            squared = ((step + back) ** 2).sum(axis=1)
            allowed = FB_RELATIVE * ((step**2).sum(1) + (back**2).sum(1)) + FB_ABSOLUTE_PX2
            inside = (end[:, 0] >= 0) & (end[:, 0] < width) & (end[:, 1] >= 0)
            inside &= end[:, 1] < height
            out[s, col + delta] = end
            residual[s, col + delta] = step + back
            alive[s, col + delta] = (squared <= allowed) & inside
    return Chains(out, alive, residual, window)


def _arrivals(chains: Chains, t: int, sources: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Frames among ``sources`` (``[T]`` bool) whose chains reach frame ``t`` alive, and where
    they land (image pixels ``[N, 2]``)."""
    n, w = len(sources), chains.window
    s = t - (np.arange(2 * w + 1) - w)  # the start of column k landing on t
    col = np.arange(2 * w + 1)
    ok = (s >= 0) & (s < n) & (s != t)
    s, col = s[ok], col[ok]
    ok = chains.alive[s, col] & sources[s]
    return s[ok], chains.points[s[ok], col[ok]]


def pieces(chains: Chains, points: np.ndarray, occluded: np.ndarray, scale: np.ndarray) -> list:
    """The visible annotated frames cut into pieces that follow the flow: a piece ends where
    the one-frame chains between a frame and the next both miss by :data:`BREAK_PX` or
    more at 256x256 (or neither is consistent), and at every occluded frame. Lists of
    frames, in frame order."""
    out: list[list[int]] = []
    for t in range(len(points)):
        if occluded[t]:
            continue
        if not out or out[-1][-1] != t - 1:
            out.append([t])
            continue
        miss = _cut(chains, t, points, scale)
        if np.isnan(miss) or miss >= BREAK_PX:
            out.append([t])
        else:
            out[-1].append(t)
    return out


def chain_offsets(
    chains: Chains, points: np.ndarray, occluded: np.ndarray, scale: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per frame: how far (px at 256x256) the annotation is from where the chains of the
    trusted visible frames that reach it alive put the point (:func:`_offset`), how many
    reach it, and that point (image pixels ``[T, 2]``); NaN on occluded frames and where
    fewer than two chains arrive.

    Trusted are the frames of the largest of the :func:`pieces` of each visible stretch,
    and the frames of every other piece whose chains to and from those miss by under
    :data:`BREAK_PX` (median, largest piece first): a stretch that jumped onto another
    point and follows it is a piece of its own, and is measured against the rest, not the
    rest against it. Frames no trusted chain reaches are measured against the trusted ones
    and their own piece; where an untrusted piece begins or ends inside a stretch, its
    frame there and the frame across the cut get at least the miss of the one-frame chains
    across it (where the wrong piece is the longer one, the frame across the cut is its)."""
    n = len(points)
    visible = ~occluded
    trusted = np.zeros(n, bool)
    found = pieces(chains, points, occluded, scale)
    runs: dict[int, list[list[int]]] = {}
    for piece in found:
        key = piece[0]
        while key - 1 >= 0 and visible[key - 1]:
            key -= 1
        runs.setdefault(key, []).append(piece)
    for run in runs.values():
        run.sort(key=len, reverse=True)
        trusted[run[0]] = True
        for piece in run[1:]:
            if _agreement(chains, piece, points, trusted, scale) < BREAK_PX:
                trusted[piece] = True
    offset = np.full(n, np.nan)
    reach = np.zeros(n, int)
    chained = np.full((n, 2), np.nan)
    for piece in found:
        own = trusted.copy()
        own[piece] = True
        for t in piece:
            got, count, at = _offset(chains, t, points, trusted, scale)
            if count < 2:
                got, count, at = _offset(chains, t, points, own, scale)
            reach[t] = count
            if count >= 2:
                offset[t], chained[t] = got, at
    for before, after in zip(found, found[1:], strict=False):
        t = after[0]
        if before[-1] != t - 1 or (trusted[t - 1] and trusted[t]):
            continue  # not a cut inside a stretch, or one the rest agrees with
        miss = _cut(chains, t, points, scale)
        if not np.isnan(miss):
            offset[t - 1 : t + 1] = np.fmax(offset[t - 1 : t + 1], miss)
    return offset, reach, chained


def _agreement(
    chains: Chains, piece: list[int], points: np.ndarray, trusted: np.ndarray, scale: np.ndarray
) -> float:
    """The median miss (px at 256x256) of the chains between the frames of ``piece`` and
    the ``trusted`` frames, both ways: from a trusted frame onto the piece's annotation and
    from the piece's onto a trusted annotation. NaN where no chain joins them."""
    own = np.zeros(len(points), bool)
    own[piece] = True
    misses = []
    for t in np.flatnonzero(own | trusted):
        _, landed = _arrivals(chains, int(t), trusted if own[t] else own)
        misses += list(np.hypot(*((points[t] - landed) * scale).T))
    return float(np.median(misses)) if misses else float("nan")


def _cut(chains: Chains, t: int, points: np.ndarray, scale: np.ndarray) -> float:
    """How far (px at 256x256) the consistent one-frame chains between frames ``t - 1`` and
    ``t`` miss the annotation, the smaller of the two; NaN when neither is consistent."""
    w = chains.window
    misses = [
        float(np.hypot(*((points[end] - chains.points[start, col]) * scale)))
        for start, end, col in ((t - 1, t, w + 1), (t, t - 1, w - 1))
        if chains.alive[start, col]
    ]
    return min(misses) if misses else float("nan")


def _offset(
    chains: Chains, t: int, points: np.ndarray, sources: np.ndarray, scale: np.ndarray
) -> tuple[float, int, np.ndarray]:
    """Where the chains from ``sources`` put the point on ``t`` (their landing points fitted
    as a line in their length, at length 0; the median under three chains or one length),
    its distance from the annotation (px at 256x256; NaN under two chains) and how many
    chains arrived."""
    came, landed = _arrivals(chains, t, sources)
    if len(landed) < 2:
        return float("nan"), len(landed), np.full(2, np.nan)
    k = (t - came).astype(np.float64)
    if len(landed) >= 3 and np.ptp(k) > 0:
        design = np.stack([np.ones_like(k), k], axis=1)
        coef, *_ = np.linalg.lstsq(design, landed, rcond=None)
        at = coef[0]
    else:
        at = np.median(landed, axis=0)
    return float(np.hypot(*((points[t] - at) * scale))), len(landed), at


def patch_at(frames: Any, t: int, xy: np.ndarray, scale: np.ndarray) -> np.ndarray:
    """The grey patch ``[PATCH, PATCH]`` float32 around image point ``xy`` of frame ``t``,
    ``frames`` ``[T, 256, 256]`` grey (sub-pixel, ``cv2.getRectSubPix``)."""
    x, y = np.asarray(xy, np.float64) * scale
    image = np.asarray(frames[t], np.float32)
    return cv2.getRectSubPix(image, (PATCH, PATCH), (float(x) - 0.5, float(y) - 0.5))


def zncc(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Zero-mean normalised cross-correlation of patches ``[..., P, P]``; 0 for a flat one."""
    a = a - a.mean(axis=(-2, -1), keepdims=True)
    b = b - b.mean(axis=(-2, -1), keepdims=True)
    norm = np.sqrt((a**2).sum(axis=(-2, -1)) * (b**2).sum(axis=(-2, -1)))
    return np.where(norm > 1e-6, (a * b).sum(axis=(-2, -1)) / np.maximum(norm, 1e-6), 0.0)


def hidden_but_seen(
    chains: Chains,
    frames: Any,
    points: np.ndarray,
    occluded: np.ndarray,
    scale: np.ndarray,
    look: float,
) -> np.ndarray:
    """Per occluded frame: for how many frames into its occluded stretch the chain from the
    end frame of the visible stretch next to it stays alive with a patch that still looks
    like the point (``1 - ZNCC`` under ``look`` against the end frame's patch, and under
    :data:`LOOK_DEEP` against each of the :data:`DEEP` visible frames' before it), on
    every frame it stays so (the larger, where chains from both ends reach); 0 elsewhere.

    The frames deeper in the stretch keep the chain from following an occluder's edge: on
    the last frame before the point is covered its patch often holds the edge already,
    and the flow carries the edge on, looking the same, but not like the point's look a
    few frames before."""
    n, w = len(points), chains.window
    seen = np.zeros(n)
    for t in range(n):
        if occluded[t]:
            continue
        for delta in (-1, 1):
            if not (0 <= t + delta < n) or not occluded[t + delta]:
                continue  # not the end of a visible stretch on this side
            ref = patch_at(frames, t, points[t], scale)
            deeper = (t - delta * j for j in range(1, DEEP + 1))
            deep = [
                patch_at(frames, d, points[d], scale)
                for d in deeper
                if 0 <= d < n and not occluded[d]
            ]
            carried = 0
            for k in range(1, w + 1):
                u = t + delta * k
                if not (0 <= u < n) or not occluded[u] or not chains.alive[t, w + delta * k]:
                    break
                if np.hypot(*(chains.residual[t, w + delta * k] * scale)) > SEEN_FB_PX:
                    break
                patch = patch_at(frames, u, chains.points[t, w + delta * k], scale)
                if 1.0 - float(zncc(patch, ref)) > look:
                    break
                if any(1.0 - float(zncc(patch, p)) > LOOK_DEEP for p in deep):
                    break
                carried = k
            for k in range(1, carried + 1):
                seen[t + delta * k] = max(seen[t + delta * k], carried)
    return seen


def frame_evidence(
    flow: Any,
    frames: Any,
    points: np.ndarray,
    occluded: np.ndarray,
    size: tuple[int, int],
    look: float = LOOK,
) -> Evidence:
    """The :class:`Evidence` of a dense track (``points`` ``[T, 2]`` image pixels, NaN or
    anything where ``occluded``) of a video of ``size`` ``(width, height)``, on ``flow`` (a
    :class:`assist.track.VideoFlow` at that size) and ``frames`` (``[T, 256, 256]`` grey,
    the video resized)."""
    scale = np.array([256.0 / size[0], 256.0 / size[1]])
    occluded = np.asarray(occluded, bool)
    filled = np.where(occluded[:, None], 0.0, np.asarray(points, np.float64))
    chains = chain_all(flow, filled, ~occluded, WINDOW)
    offset, reach, chained = chain_offsets(chains, filled, occluded, scale)
    seen = hidden_but_seen(chains, frames, filled, occluded, scale, look)
    kept = np.where(occluded[:, None], np.nan, filled)
    return Evidence(kept, offset, reach, seen, chained)
