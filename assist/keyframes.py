"""The keyframe grammar of a track: ``ENTER (MOVE)* EXIT?`` segments, validated once here.

A track is a list of clicked keyframes. ``ENTER`` starts a visible segment, ``MOVE`` corrects
the position inside it, ``EXIT`` marks its last visible frame. Only the last segment may lack
an ``EXIT``; a one-frame segment has ``ENTER`` and ``EXIT`` on the same frame. Every other
list is rejected with a :class:`KeyframeError` that names the offending keyframe.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import Any, Literal

Kind = Literal["ENTER", "MOVE", "EXIT"]
KINDS: tuple[Kind, ...] = ("ENTER", "MOVE", "EXIT")
_KIND_ORDER = {"ENTER": 0, "MOVE": 1, "EXIT": 2}


@dataclass(frozen=True)
class Keyframe:
    """One click: frame ``t``, image point ``(x, y)``, and its kind."""

    t: int
    x: float
    y: float
    kind: Kind

    def as_dict(self) -> dict[str, Any]:
        return {"t": self.t, "x": self.x, "y": self.y, "kind": self.kind}


@dataclass(frozen=True)
class Segment:
    """A visible stretch: keyframes from its ``ENTER`` to its ``EXIT`` (if any), in order."""

    keyframes: tuple[Keyframe, ...]

    @property
    def start(self) -> int:
        return self.keyframes[0].t

    @property
    def closed(self) -> bool:
        return self.keyframes[-1].kind == "EXIT"


class KeyframeError(ValueError):
    """An invalid keyframe list; ``index`` is the offending keyframe's position as given."""

    def __init__(self, index: int | None, message: str) -> None:
        self.index = index
        prefix = f"keyframe {index}: " if index is not None else ""
        super().__init__(prefix + message)


def _describe(index: int, kf: Keyframe) -> str:
    return f"keyframe {index} (t={kf.t}, {kf.kind})"


def parse_keyframes(
    raw: Iterable[Mapping[str, Any] | Keyframe], n_frames: int, width: float, height: float
) -> list[Keyframe]:
    """Check ``raw`` against the grammar and the video's extent; return keyframes in frame order.

    Keyframes may be given in any order; they are sorted by frame (``ENTER`` before ``EXIT`` on
    the same frame). Raises :class:`KeyframeError` naming the first offending keyframe.
    """
    items: list[tuple[int, Keyframe]] = []
    for index, item in enumerate(raw):
        kf = item if isinstance(item, Keyframe) else _coerce(index, item)
        if not 0 <= kf.t < n_frames:
            raise KeyframeError(index, f"frame t={kf.t} is outside the video (0..{n_frames - 1})")
        if not (0.0 <= kf.x <= width and 0.0 <= kf.y <= height):
            raise KeyframeError(
                index,
                f"point ({kf.x}, {kf.y}) is outside the image (0..{width} x 0..{height})",
            )
        items.append((index, kf))
    items.sort(key=lambda pair: (pair[1].t, _KIND_ORDER[pair[1].kind]))

    open_since: tuple[int, Keyframe] | None = None
    previous: tuple[int, Keyframe] | None = None
    for index, kf in items:
        if kf.kind == "ENTER":
            if open_since is not None:
                raise KeyframeError(
                    index,
                    f"ENTER at t={kf.t} while the segment that entered at t={open_since[1].t} "
                    "has no EXIT",
                )
            if previous is not None and previous[1].t == kf.t:
                raise KeyframeError(
                    index, f"ENTER at t={kf.t} is on the same frame as {_describe(*previous)}"
                )
            open_since = (index, kf)
        else:
            if open_since is None:
                after = f" after the EXIT at t={previous[1].t}" if previous else ""
                raise KeyframeError(
                    index, f"{kf.kind} at t={kf.t} is outside a segment{after}: ENTER first"
                )
            assert previous is not None
            same_frame = previous[1].t == kf.t
            one_frame_segment = kf.kind == "EXIT" and previous[1] is open_since[1]
            if same_frame and not one_frame_segment:
                raise KeyframeError(
                    index, f"{kf.kind} at t={kf.t} is on the same frame as {_describe(*previous)}"
                )
            if kf.kind == "EXIT":
                open_since = None
        previous = (index, kf)
    return [kf for _, kf in items]


def _coerce(index: int, item: Mapping[str, Any]) -> Keyframe:
    if not isinstance(item, Mapping):
        raise KeyframeError(index, "must be an object with t, x, y and kind")
    missing = [key for key in ("t", "x", "y", "kind") if key not in item]
    if missing:
        raise KeyframeError(index, f"missing {', '.join(missing)}")
    t, x, y, kind = item["t"], item["x"], item["y"], item["kind"]
    if isinstance(t, bool) or not isinstance(t, int):
        raise KeyframeError(index, f"t must be an integer frame index, got {t!r}")
    for name, value in (("x", x), ("y", y)):
        is_number = isinstance(value, int | float) and not isinstance(value, bool)
        if not is_number or not math.isfinite(value):
            raise KeyframeError(index, f"{name} must be a finite number, got {value!r}")
    if kind not in KINDS:
        raise KeyframeError(index, f"kind must be one of ENTER, MOVE, EXIT, got {kind!r}")
    return Keyframe(t=t, x=float(x), y=float(y), kind=kind)


def segments(keyframes: list[Keyframe]) -> list[Segment]:
    """Split keyframes already checked by :func:`parse_keyframes` into visible segments."""
    out: list[Segment] = []
    current: list[Keyframe] = []
    for kf in keyframes:
        current.append(kf)
        if kf.kind == "EXIT":
            out.append(Segment(tuple(current)))
            current = []
    if current:
        out.append(Segment(tuple(current)))
    return out
