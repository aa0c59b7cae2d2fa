"""Synthetic videos with exact ground-truth point tracks, deterministic from a seed.

Tests, benchmarks, the demo project and model training need videos whose true motion is known
exactly. A video here is a stack of 2-D layers drawn back to front: a background (a photograph
or texture shipped with scikit-image, seen through a moving, shaking camera) and sprites cut
from photographs with random blob-shaped masks. Every layer has, per frame, a homography from
its *rest* coordinates to image coordinates and optionally a smooth invertible warp, so any
pixel of any frame maps exactly to a point of the layer's texture and from there to every
other frame. A point is occluded where a nearer layer covers it (alpha > 0.5) or where it lies
outside the frame. Lighting change, sensor noise and JPEG compression alter appearance only.

Coordinates follow DESIGN.md: ``(x, y)`` in pixels, origin at the outer top-left corner, the
centre of pixel ``(col, row)`` at ``(col + 0.5, row + 0.5)``. Rendering conjugates every map
by the half-pixel shift before handing it to OpenCV (whose pixel centres are integers), so the
rendered image of a texture point lies at its ground-truth position; the only rendering error
is OpenCV's 1/32-pixel fixed-point interpolation (at most 1/64 px).

Entry points: :func:`make_video` (random scene from a seed), :func:`make_translation_video`
(a textured plane translating at a known velocity), :class:`SyntheticVideo` (``frames``,
``frame(t)``, ``tracks(queries)``, ``sample_tracks(n, rng)``, ``true_flow(t0, t1)``,
``label_map(t)``) and :func:`write_video` (H.264 mp4 via PyAV).
"""

from __future__ import annotations

import functools
from collections.abc import Iterator
from dataclasses import dataclass, field
from fractions import Fraction
from pathlib import Path
from typing import Any

import av
import cv2
import numpy as np
import skimage.data
from scipy.ndimage import gaussian_filter1d

# Photographs and textures of skimage.data that ship with the wheel (no download needed).
COLOR_PHOTOS: tuple[str, ...] = (
    "astronaut",
    "coffee",
    "chelsea",
    "rocket",
    "immunohistochemistry",
)
GRAY_TEXTURES: tuple[str, ...] = ("brick", "grass", "gravel", "camera", "moon")

_COVER = 0.5  # alpha above which a layer hides what lies behind it
_MOSAIC_CELL = 256  # px; every picture above is at least 300 px on its short side


@functools.cache
def _photo(name: str) -> np.ndarray:
    """``skimage.data.<name>`` as float32 RGB ``[h, w, 3]`` in 0..255 (read-only, cached)."""
    image = np.asarray(getattr(skimage.data, name)(), dtype=np.float32)
    if image.ndim == 2:
        image = np.repeat(image[..., None], 3, axis=2)
    image = np.ascontiguousarray(image[..., :3])
    image.setflags(write=False)
    return image


def _picture(rng: np.random.Generator) -> np.ndarray:
    """A random photograph, or a grey texture tinted with a random colour."""
    names = COLOR_PHOTOS + GRAY_TEXTURES
    name = names[rng.integers(len(names))]
    image = _photo(name)
    if name in GRAY_TEXTURES:
        image = image * rng.uniform(0.55, 1.15, size=3).astype(np.float32)
    return image


def _crop(
    rng: np.random.Generator, picture: np.ndarray, size: tuple[int, int], fill: float
) -> np.ndarray:
    """A random crop of ``picture`` with the aspect of ``size`` ``(w, h)``, resized to it.

    The crop spans ``fill`` (0..1] of the largest such crop the picture allows.
    """
    ph, pw = picture.shape[:2]
    scale = min(pw / size[0], ph / size[1]) * fill
    cw, ch = max(int(size[0] * scale), 1), max(int(size[1] * scale), 1)
    cx, cy = rng.integers(0, pw - cw + 1), rng.integers(0, ph - ch + 1)
    shrink = cw > size[0]
    return cv2.resize(
        np.ascontiguousarray(picture[cy : cy + ch, cx : cx + cw]),
        size,
        interpolation=cv2.INTER_AREA if shrink else cv2.INTER_CUBIC,
    )


def _backdrop(rng: np.random.Generator, size: tuple[int, int]) -> np.ndarray:
    """A background texture of ``size`` ``(w, h)``: one picture where that needs little
    enlarging, else a mosaic of pictures at their own resolution, so that large frames have
    the fine detail of real footage rather than the blur of a 4x enlargement (which makes the
    flow presets look alike at 1080p)."""
    picture = _picture(rng)
    ph, pw = picture.shape[:2]
    if min(pw / size[0], ph / size[1]) >= 1 / 1.5:
        return _crop(rng, picture, size, rng.uniform(0.7, 1.0))
    cell = _MOSAIC_CELL
    w, h = size
    mosaic = np.empty((h, w, 3), np.float32)
    for y in range(0, h, cell):
        for x in range(0, w, cell):
            tile = _picture(rng)
            native = cell / min(tile.shape[:2])  # crop fill that keeps the picture's scale
            mosaic[y : y + cell, x : x + cell] = _crop(rng, tile, (cell, cell), native)[
                : h - y, : w - x
            ]
    return mosaic


def _translation(tx: float, ty: float) -> np.ndarray:
    return np.array([[1.0, 0.0, tx], [0.0, 1.0, ty], [0.0, 0.0, 1.0]])


# Image coordinates -> OpenCV index coordinates (pixel centres at integers) and back.
_TO_INDEX = _translation(-0.5, -0.5)
_FROM_INDEX = _translation(0.5, 0.5)


def _apply_homography(h: np.ndarray, points: np.ndarray) -> np.ndarray:
    """``h`` ``[..., 3, 3]`` applied to ``points`` ``[..., 2]`` (broadcast), as ``(x, y)``."""
    x, y = points[..., 0], points[..., 1]
    hx = h[..., 0, 0] * x + h[..., 0, 1] * y + h[..., 0, 2]
    hy = h[..., 1, 0] * x + h[..., 1, 1] * y + h[..., 1, 2]
    hw = h[..., 2, 0] * x + h[..., 2, 1] * y + h[..., 2, 2]
    return np.stack([hx / hw, hy / hw], axis=-1)


def _bilinear(image: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Sample a 2-D ``image`` at image-coordinate ``points`` ``[..., 2]``; zero outside."""
    h, w = image.shape
    padded = np.pad(image, 1)
    x = np.clip(points[..., 0] - 0.5 + 1.0, 0.0, w + 1.0)  # index into the padded image
    y = np.clip(points[..., 1] - 0.5 + 1.0, 0.0, h + 1.0)
    x0 = np.minimum(np.floor(x).astype(np.intp), w)
    y0 = np.minimum(np.floor(y).astype(np.intp), h)
    fx, fy = x - x0, y - y0
    top = padded[y0, x0] * (1 - fx) + padded[y0, x0 + 1] * fx
    bottom = padded[y0 + 1, x0] * (1 - fx) + padded[y0 + 1, x0 + 1] * fx
    return top * (1 - fy) + bottom * fy


@dataclass(frozen=True, eq=False)
class Warp:
    """A smooth invertible deformation of a layer's rest coordinates, changing per frame.

    ``u = v + sum_k amplitudes[t, k] * directions[k] * sin(2 pi frequencies[k] . v + phases[k])``
    maps rest coordinates ``v`` to texture coordinates ``u``. Its Lipschitz constant is kept
    below 1/2, so ``v -> u`` is a bijection and :meth:`invert` (a fixed-point iteration)
    converges geometrically.

    ``amplitudes`` ``[T, K]`` px, ``directions`` ``[K, 2]`` unit vectors, ``frequencies``
    ``[K, 2]`` cycles per pixel, ``phases`` ``[K]`` radians.
    """

    amplitudes: np.ndarray
    directions: np.ndarray
    frequencies: np.ndarray
    phases: np.ndarray

    def __post_init__(self) -> None:
        gain = 2 * np.pi * np.linalg.norm(self.frequencies, axis=1)
        if float(np.max(np.abs(self.amplitudes) @ gain)) >= 0.5:
            raise ValueError("warp too strong: its Lipschitz constant must stay below 1/2")

    def max_displacement(self, t: int) -> float:
        return float(np.abs(self.amplitudes[t]).sum())

    def displacement(self, v: np.ndarray, t: np.ndarray | int) -> np.ndarray:
        """``u - v`` at rest points ``v`` ``[..., 2]`` in frames ``t`` (shape of ``v[..., 0]``)."""
        angle = 2 * np.pi * (v @ self.frequencies.T) + self.phases  # [..., K]
        return (np.sin(angle) * self.amplitudes[t]) @ self.directions  # [..., 2]

    def apply(self, v: np.ndarray, t: np.ndarray | int) -> np.ndarray:
        return v + self.displacement(v, t)

    def invert(self, u: np.ndarray, t: np.ndarray | int) -> np.ndarray:
        """Rest points ``v`` with ``apply(v, t) == u`` (to ~1e-10 px)."""
        v = u
        for _ in range(64):
            step = u - self.displacement(v, t)
            if np.max(np.abs(step - v), initial=0.0) < 1e-10:
                return step
            v = step
        return v


@dataclass(frozen=True, eq=False)
class Layer:
    """One depth layer: a texture, its coverage and its motion.

    ``texture`` float32 ``[h, w, 3]`` in 0..255; ``alpha`` float32 ``[h, w]`` in 0..1, or
    ``None`` for an opaque layer extended beyond its texture by mirroring (the background).
    ``homographies`` ``[T, 3, 3]`` map rest coordinates to image coordinates in frame ``t``;
    texture coordinates are rest coordinates, deformed by ``warp`` when there is one.
    """

    texture: np.ndarray
    alpha: np.ndarray | None
    homographies: np.ndarray
    warp: Warp | None = None
    inverses: np.ndarray = field(init=False, repr=False)
    _premultiplied: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "inverses", np.linalg.inv(self.homographies))
        if self.alpha is None:
            rgba = np.ascontiguousarray(self.texture, dtype=np.float32)
        else:
            a = self.alpha[..., None].astype(np.float32)
            rgba = np.concatenate([self.texture * a, a], axis=2).astype(np.float32)
        object.__setattr__(self, "_premultiplied", rgba)

    def to_texture(self, points: np.ndarray, t: np.ndarray | int) -> np.ndarray:
        """Texture coordinates of image ``points`` ``[..., 2]`` seen in frames ``t``."""
        rest = _apply_homography(self.inverses[t], points)
        return rest if self.warp is None else self.warp.apply(rest, t)

    def to_image(self, uv: np.ndarray, t: np.ndarray | int) -> np.ndarray:
        """Image coordinates in frames ``t`` of texture points ``uv`` ``[..., 2]``."""
        rest = uv if self.warp is None else self.warp.invert(uv, t)
        return _apply_homography(self.homographies[t], rest)

    def coverage(self, points: np.ndarray, t: np.ndarray | int) -> np.ndarray:
        """Alpha of this layer at image ``points`` in frames ``t`` (bilinear)."""
        if self.alpha is None:
            return np.ones(points.shape[:-1])
        return _bilinear(self.alpha, self.to_texture(points, t))

    def _footprint(self, t: int, height: int, width: int) -> tuple[int, int, int, int] | None:
        """Pixel box ``(x0, y0, x1, y1)`` of the frame this layer can touch in frame ``t``."""
        if self.alpha is None:
            return 0, 0, width, height
        h, w = self.alpha.shape
        m = 0.0 if self.warp is None else self.warp.max_displacement(t)
        corners = np.array([[-m, -m], [w + m, -m], [-m, h + m], [w + m, h + m]])
        xy = _apply_homography(self.homographies[t], corners)
        x0, y0 = np.floor(xy.min(axis=0)).astype(int) - 1
        x1, y1 = np.ceil(xy.max(axis=0)).astype(int) + 1
        x0, y0, x1, y1 = max(x0, 0), max(y0, 0), min(x1, width), min(y1, height)
        return (x0, y0, x1, y1) if x0 < x1 and y0 < y1 else None

    def _sample(self, t: int, box: tuple[int, int, int, int]) -> np.ndarray:
        """Premultiplied texture (RGB, plus alpha for sprites) at the pixel centres of ``box``."""
        x0, y0, x1, y1 = box
        size = (x1 - x0, y1 - y0)
        border = cv2.BORDER_REFLECT_101 if self.alpha is None else cv2.BORDER_CONSTANT
        if self.warp is None:
            # Output index (i, j) of the box -> full-image index -> image coords -> rest coords
            # -> texture index. OpenCV applies it to integer indices (pixel centres).
            m = _TO_INDEX @ self.inverses[t] @ _FROM_INDEX @ _translation(x0, y0)
            return cv2.warpPerspective(
                self._premultiplied,
                m,
                size,
                flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
                borderMode=border,
            )
        xs = np.arange(x0, x1) + 0.5
        ys = np.arange(y0, y1) + 0.5
        grid = np.stack(np.meshgrid(xs, ys), axis=-1)
        uv = self.to_texture(grid, t) - 0.5
        return cv2.remap(
            self._premultiplied,
            uv[..., 0].astype(np.float32),
            uv[..., 1].astype(np.float32),
            cv2.INTER_LINEAR,
            borderMode=border,
        )


@dataclass(frozen=True, eq=False)
class Appearance:
    """Photometric changes, none of which moves a point.

    Per frame ``t`` and pixel centre ``(x, y)``: ``value * gains[t] * (1 + gradients[t] .
    ((x, y) / (W, H) - 1/2)) + offsets[t]``, then Gaussian noise of ``noise_sigma`` grey
    levels, rounding to uint8, and JPEG at ``jpeg_quality`` when it is not ``None``.
    ``gains``/``offsets`` ``[T]``, ``gradients`` ``[T, 2]``; ``None`` means no change.
    """

    gains: np.ndarray | None = None
    offsets: np.ndarray | None = None
    gradients: np.ndarray | None = None
    noise_sigma: float = 0.0
    jpeg_quality: int | None = None


@dataclass(frozen=True, eq=False)
class SampledTracks:
    """Ground truth for sampled queries.

    ``queries`` ``[N, 3]`` as ``(t, x, y)``; ``points`` ``[N, T, 2]`` as ``(x, y)``;
    ``occluded`` ``[N, T]`` bool; ``layers`` ``[N]`` the layer index of each point
    (0 is the background, higher is nearer).
    """

    queries: np.ndarray
    points: np.ndarray
    occluded: np.ndarray
    layers: np.ndarray


class SyntheticVideo:
    """A layered scene, its frames and its exact ground truth.

    ``layers`` are ordered back to front; layer 0 should be opaque (``alpha=None``) so every
    pixel shows something. Frames render on demand and are deterministic from ``seed``.
    """

    def __init__(
        self,
        layers: list[Layer],
        height: int,
        width: int,
        appearance: Appearance | None = None,
        seed: int = 0,
    ) -> None:
        if not layers or layers[0].alpha is not None:
            raise ValueError("layer 0 must be an opaque background (alpha=None)")
        n_frames = len(layers[0].homographies)
        if any(len(layer.homographies) != n_frames for layer in layers):
            raise ValueError("every layer needs one homography per frame")
        self.layers = layers
        self.n_frames = n_frames
        self.height = height
        self.width = width
        self.appearance = appearance or Appearance()
        self.seed = seed

    # -- rendering ---------------------------------------------------------------------------

    def _render(self, t: int) -> tuple[np.ndarray, np.ndarray]:
        """Noise-free composite float32 ``[H, W, 3]`` and top-layer labels int16 ``[H, W]``."""
        shape = (self.height, self.width)
        image = np.empty((*shape, 3), np.float32)
        labels = np.zeros(shape, np.int16)
        for index, layer in enumerate(self.layers):
            box = layer._footprint(t, self.height, self.width)
            if box is None:
                continue
            x0, y0, x1, y1 = box
            sample = layer._sample(t, box)
            if layer.alpha is None:
                image[y0:y1, x0:x1] = sample
                labels[y0:y1, x0:x1] = index
                continue
            alpha = sample[..., 3:]
            region = image[y0:y1, x0:x1]
            region *= 1.0 - alpha
            region += sample[..., :3]
            labels[y0:y1, x0:x1][alpha[..., 0] > _COVER] = index
        return image, labels

    def frame(self, t: int) -> np.ndarray:
        """Frame ``t`` as uint8 RGB ``[H, W, 3]``."""
        if not 0 <= t < self.n_frames:
            raise IndexError(f"frame {t} is outside 0..{self.n_frames - 1}")
        image, _ = self._render(t)
        look = self.appearance
        if look.gains is not None or look.gradients is not None:
            gain = np.full((self.height, self.width), 1.0, np.float32)
            if look.gradients is not None:
                gx, gy = look.gradients[t]
                col = (np.arange(self.width, dtype=np.float32) + 0.5) / self.width - 0.5
                row = (np.arange(self.height, dtype=np.float32) + 0.5) / self.height - 0.5
                gain += gy * row[:, None] + gx * col[None, :]
            if look.gains is not None:
                gain *= look.gains[t]
            image *= gain[..., None]
        if look.offsets is not None:
            image += look.offsets[t]
        if look.noise_sigma > 0:
            rng = np.random.default_rng([self.seed, t])
            image += rng.standard_normal(image.shape, dtype=np.float32) * look.noise_sigma
        frame = np.clip(np.rint(image), 0, 255).astype(np.uint8)
        if look.jpeg_quality is not None:
            ok, data = cv2.imencode(
                ".jpg", frame[..., ::-1], [cv2.IMWRITE_JPEG_QUALITY, look.jpeg_quality]
            )
            if not ok:
                raise RuntimeError("JPEG encoding failed")
            frame = cv2.imdecode(data, cv2.IMREAD_COLOR)[..., ::-1].copy()
        return frame

    def iter_frames(self) -> Iterator[np.ndarray]:
        """Frames one at a time (memory for one frame only)."""
        return (self.frame(t) for t in range(self.n_frames))

    @functools.cached_property
    def frames(self) -> np.ndarray:
        """All frames, uint8 ``[T, H, W, 3]`` (rendered on first access, then kept)."""
        return np.stack(list(self.iter_frames()))

    def label_map(self, t: int) -> np.ndarray:
        """Index of the nearest layer covering each pixel centre of frame ``t``, ``[H, W]``."""
        return self._render(t)[1]

    # -- ground truth ------------------------------------------------------------------------

    def _layer_at(self, points: np.ndarray, t: np.ndarray | int) -> np.ndarray:
        """Index of the nearest layer covering each image point ``[N, 2]`` in its frame."""
        index = np.zeros(len(points), np.intp)
        for k in range(1, len(self.layers)):
            index[self.layers[k].coverage(points, t) > _COVER] = k
        return index

    def _follow(
        self,
        layer: int,
        points: np.ndarray,
        t_from: np.ndarray | int,
        t_to: np.ndarray | int,
    ) -> tuple[np.ndarray, np.ndarray]:
        """Where points ``[N, 2]`` of ``layer`` seen in frames ``t_from`` (int or ``[N]``) are
        in frames ``t_to`` (int, or ``[N, S]``): positions ``[N, 2]`` or ``[N, S, 2]``, and
        occlusion (outside the frame, or behind a nearer layer) of the same leading shape."""
        uv = self.layers[layer].to_texture(points, t_from)
        if np.ndim(t_to) == 2:
            uv = np.broadcast_to(uv[:, None, :], (*np.shape(t_to), 2))
        out = self.layers[layer].to_image(uv, t_to)
        x, y = out[..., 0], out[..., 1]
        occluded = (x < 0) | (x >= self.width) | (y < 0) | (y >= self.height)
        for nearer in self.layers[layer + 1 :]:
            occluded |= nearer.coverage(out, t_to) > _COVER
        return out, occluded

    def _ground_truth(self, queries: np.ndarray) -> SampledTracks:
        queries = np.asarray(queries, dtype=np.float64).reshape(-1, 3)
        t = queries[:, 0].astype(np.intp)
        xy = queries[:, 1:]
        if np.any(t != queries[:, 0]) or np.any((t < 0) | (t >= self.n_frames)):
            raise ValueError(f"query frames must be integers in 0..{self.n_frames - 1}")
        inside = (xy >= 0).all(axis=1) & (xy[:, 0] < self.width) & (xy[:, 1] < self.height)
        if not inside.all():
            raise ValueError("query points must lie inside the frame")
        points = np.empty((len(queries), self.n_frames, 2))
        occluded = np.empty((len(queries), self.n_frames), bool)
        layers = self._layer_at(xy, t)
        frames = np.arange(self.n_frames)
        for k in np.unique(layers):
            sel = layers == k
            t_to = np.broadcast_to(frames, (int(sel.sum()), self.n_frames))
            points[sel], occluded[sel] = self._follow(int(k), xy[sel], t[sel], t_to)
        return SampledTracks(queries, points, occluded, layers)

    def tracks(self, queries: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Ground truth for ``queries`` ``[N, 3]`` as ``(t, x, y)`` in image coordinates.

        Each query belongs to the nearest layer covering it in its frame. Returns ``points``
        ``[N, T, 2]`` float64 as ``(x, y)`` (also where occluded) and ``occluded`` ``[N, T]``.
        """
        truth = self._ground_truth(queries)
        return truth.points, truth.occluded

    def sample_tracks(
        self,
        n: int,
        rng: np.random.Generator,
        object_fraction: float = 2 / 3,
        query_frame: int | None = None,
    ) -> SampledTracks:
        """Ground-truth tracks of ``n`` random visible points, sub-pixel positions.

        About ``object_fraction`` of them lie on objects (layers above the background, as far
        as frames have enough object pixels), the rest on the background. Query frames are
        uniform over the video, or all ``query_frame``.
        """
        if query_frame is None:
            frames = rng.integers(0, self.n_frames, size=n)
        else:
            frames = np.full(n, query_frame)
        on_object = rng.random(n) < object_fraction
        queries = np.empty((n, 3))
        for t in np.unique(frames):
            rows = np.flatnonzero(frames == t)
            labels = self.label_map(int(t)).ravel()
            pools = {True: np.flatnonzero(labels > 0), False: np.flatnonzero(labels == 0)}
            for obj in (True, False):
                want = rows[on_object[rows] == obj]
                pool = pools[obj] if len(pools[obj]) else pools[not obj]
                pick = pool[rng.integers(0, len(pool), size=len(want))]
                queries[want, 0] = t
                queries[want, 1] = pick % self.width + rng.random(len(want))
                queries[want, 2] = pick // self.width + rng.random(len(want))
        return self._ground_truth(queries)

    def true_flow(self, t0: int, t1: int) -> tuple[np.ndarray, np.ndarray]:
        """Exact dense flow from frame ``t0`` to ``t1`` (``t1 = t0 + 1`` forward, ``t0 - 1``
        backward): ``flow[row, col] = (dx, dy)`` float32 ``[H, W, 2]`` of each pixel centre's
        visible point, and ``occluded`` ``[H, W]`` where that point is hidden in ``t1``."""
        xs = np.arange(self.width) + 0.5
        ys = np.arange(self.height) + 0.5
        grid = np.stack(np.meshgrid(xs, ys), axis=-1).reshape(-1, 2)
        labels = self._layer_at(grid, t0)
        flow = np.empty_like(grid)
        occluded = np.empty(len(grid), bool)
        for k in np.unique(labels):
            sel = labels == k
            out, occluded[sel] = self._follow(int(k), grid[sel], t0, t1)
            flow[sel] = out - grid[sel]
        shape = (self.height, self.width)
        return flow.reshape(*shape, 2).astype(np.float32), occluded.reshape(shape)


# -- random scenes -----------------------------------------------------------------------------


@dataclass(frozen=True)
class SyntheticOptions:
    """Knobs of :func:`make_video`; every strength is relative (1 = default, 0 = off).

    Distances scale with ``min(height, width) / 256`` so a scene looks alike at any size.
    """

    n_objects: int = 4  # sprites in front of the background, random depth order
    exiting_objects: int = 1  # of which this many leave the frame during the video
    nonrigid: bool = True  # every other sprite stretches, shears and warps smoothly
    camera_motion: float = 1.0  # slow pan, zoom, roll and perspective tilt
    shake: float = 1.0  # high-frequency camera jitter, ~1.5 px std at 256 px
    object_speed: float = 1.0  # sprite translation and rotation speed
    lighting: float = 1.0  # global gain/offset drift and a moving brightness gradient
    noise_sigma: float = 2.0  # Gaussian sensor noise, grey levels
    jpeg_quality: int | None = None  # JPEG-compress each frame at this quality


def _smooth(rng: np.random.Generator, n: int, sigma: float, dims: int = 1) -> np.ndarray:
    """A stationary random curve ``[n, dims]``: white noise Gaussian-filtered over ``sigma``
    frames, scaled to unit standard deviation (exactly, so short clips move like long ones)."""
    pad = int(4 * sigma) + 1
    noise = rng.standard_normal((n + 2 * pad, dims))
    curve = gaussian_filter1d(noise, sigma, axis=0, truncate=4.0)[pad : pad + n]
    impulse = np.zeros(2 * pad + 1)
    impulse[pad] = 1.0
    return curve / np.linalg.norm(gaussian_filter1d(impulse, sigma, truncate=4.0))


def _rotation(theta: float) -> np.ndarray:
    c, s = np.cos(theta), np.sin(theta)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _linear(a: np.ndarray) -> np.ndarray:
    """A 2x2 matrix as a 3x3 homography."""
    h = np.eye(3)
    h[:2, :2] = a
    return h


def _camera(
    rng: np.random.Generator, n: int, height: int, width: int, opt: SyntheticOptions
) -> tuple[np.ndarray, np.ndarray]:
    """World -> image homographies ``[n, 3, 3]``, with shake and without it (``steady``).

    The world point at the image centre drifts and wanders; the camera also rolls, zooms and
    tilts (perspective) slowly, and shakes with a correlation time of about one frame.
    """
    k = min(height, width) / 256
    motion, shake = opt.camera_motion, opt.shake
    drift = rng.normal(0, 0.4 * k, 2) * motion
    pan = drift * np.arange(n)[:, None] + _smooth(rng, n, 20, 2) * 6 * k * motion
    roll = _smooth(rng, n, 25)[:, 0] * 0.03 * motion
    zoom = np.exp(_smooth(rng, n, 25)[:, 0] * 0.05 * motion)
    tilt = _smooth(rng, n, 25, 2) * 1e-4 / k * motion
    jitter = _smooth(rng, n, 0.8, 3) * shake
    centre = np.array([width / 2, height / 2])
    cams, steady = np.empty((2, n, 3, 3))
    for t in range(n):
        perspective = np.eye(3)
        perspective[2, :2] = tilt[t]
        lens = _linear(np.eye(2) * zoom[t]) @ perspective @ _translation(*-(centre + pan[t]))
        steady[t] = _translation(*centre) @ _rotation(roll[t]) @ lens
        cams[t] = (
            _translation(*(centre + jitter[t, :2] * 1.5 * k))
            @ _rotation(roll[t] + jitter[t, 2] * 0.002)
            @ lens
        )
    return cams, steady


def _background(
    rng: np.random.Generator, cams: np.ndarray, height: int, width: int
) -> tuple[Layer, np.ndarray]:
    """A background covering everything the cameras see, and the world shift that makes
    world coordinates its texture coordinates (right-multiply the cameras by it)."""
    corners = np.array([[0, 0], [width, 0], [0, height], [width, height]], float)
    seen = _apply_homography(np.linalg.inv(cams)[:, None], corners[None]).reshape(-1, 2)
    margin = 4.0
    low = seen.min(axis=0) - margin
    size = np.ceil(seen.max(axis=0) + margin - low).astype(int)
    shift = _translation(*low)
    texture = _backdrop(rng, (int(size[0]), int(size[1])))
    return Layer(texture=texture, alpha=None, homographies=cams @ shift), shift


def _sprite(rng: np.random.Generator, diameter: float) -> tuple[np.ndarray, np.ndarray]:
    """A blob-shaped cut-out of a random picture: texture ``[s, s, 3]`` and alpha ``[s, s]``."""
    side = int(np.ceil(diameter)) + 4
    picture = _picture(rng)
    # The most textured of a few random crops: flat sprites teach a tracker nothing.
    crops = [_crop(rng, picture, (side, side), rng.uniform(0.25, 0.6)) for _ in range(4)]
    texture = max(crops, key=lambda c: float(cv2.Laplacian(c.mean(axis=2), cv2.CV_32F).var()))
    # Star-convex outline r(theta) with a few random harmonics, antialiased over ~1 px.
    harmonics = np.arange(2, 6)
    weights = rng.uniform(-0.25, 0.25, len(harmonics)) / harmonics
    phases = rng.uniform(0, 2 * np.pi, len(harmonics))
    c = side / 2
    yy, xx = np.mgrid[0:side, 0:side] + 0.5
    theta = np.arctan2(yy - c, xx - c)
    shape = 1 + (weights * np.cos(harmonics * theta[..., None] + phases)).sum(axis=-1)
    radius = shape * (diameter / 2) / (1 + np.abs(weights).sum())
    alpha = np.clip(radius - np.hypot(xx - c, yy - c) + 0.5, 0.0, 1.0).astype(np.float32)
    return texture, alpha


def _distance_to_border(start: np.ndarray, direction: np.ndarray, height: int, width: int) -> float:
    """Distance along ``direction`` from ``start`` to the frame border."""
    limits = []
    for axis, extent in ((0, width), (1, height)):
        d = direction[axis]
        if abs(d) > 1e-9:
            limits.append(((extent if d > 0 else 0) - start[axis]) / d)
    return min(limits)


def _object(
    rng: np.random.Generator,
    n: int,
    height: int,
    width: int,
    cams: np.ndarray,
    steady: np.ndarray,
    exiting: bool,
    nonrigid: bool,
    opt: SyntheticOptions,
) -> Layer:
    k = min(height, width) / 256
    diameter = min(height, width) * rng.uniform(0.18, 0.38)
    texture, alpha = _sprite(rng, diameter)
    side = alpha.shape[0]
    start = np.array([width, height]) * rng.uniform(0.2, 0.8, 2)
    heading = rng.uniform(0, 2 * np.pi)
    direction = np.array([np.cos(heading), np.sin(heading)])
    if exiting:
        # Fully out of view ~80% into the video. A fast object on a long clip starts outside
        # and enters first; on a clip too short to leave at 1-3 px/frame it moves faster.
        speed = rng.uniform(1.0, 3.0) * k * opt.object_speed
        t_exit = 0.8 * max(n - 1, 1)
        ahead = _distance_to_border(start, direction, height, width) + diameter
        behind = _distance_to_border(start, -direction, height, width) + diameter
        back = float(np.clip(speed * t_exit - ahead, 0.0, behind))
        speed = (ahead + back) / t_exit
        start = start - direction * back
    else:
        speed = rng.uniform(0.1, 1.0) * k * opt.object_speed
    path = start + direction * speed * np.arange(n)[:, None]
    path += _smooth(rng, n, 15, 2) * 4 * k * opt.object_speed
    # ``path`` is where the steady camera sees the object; it shakes with the real one.
    world = _apply_homography(np.linalg.inv(steady), path)
    spin = rng.uniform(-0.015, 0.015) * opt.object_speed
    angle = rng.uniform(0, 2 * np.pi) + spin * np.arange(n)
    angle += _smooth(rng, n, 15)[:, 0] * 0.1 * opt.object_speed
    scale = np.exp(_smooth(rng, n, 20)[:, 0] * 0.1)
    stretch = _smooth(rng, n, 12, 2) * 0.08 if nonrigid else np.zeros((n, 2))
    homographies = np.empty((n, 3, 3))
    for t in range(n):
        e, s = stretch[t]
        deform = np.array([[1 + e, s], [s, 1 - e]])
        homographies[t] = (
            cams[t]
            @ _translation(*world[t])
            @ _rotation(angle[t])
            @ _linear(deform * scale[t])
            @ _translation(-side / 2, -side / 2)
        )
    warp = None
    if nonrigid:
        modes = 3
        periods = side * rng.uniform(0.6, 1.5, (modes, 1))
        headings = rng.uniform(0, 2 * np.pi, (modes, 2))
        frequencies = np.stack([np.cos(headings[:, 0]), np.sin(headings[:, 0])], 1) / periods
        directions = np.stack([np.cos(headings[:, 1]), np.sin(headings[:, 1])], 1)
        gain = 2 * np.pi * np.linalg.norm(frequencies, axis=1)
        # Amplitudes oscillate in time; their total Lipschitz constant stays at <= 0.3.
        amplitudes = _smooth(rng, n, 12, modes) * (0.1 / gain)
        amplitudes *= min(1.0, 0.3 / max(float(np.abs(amplitudes).dot(gain).max()), 1e-12))
        warp = Warp(amplitudes, directions, frequencies, rng.uniform(0, 2 * np.pi, modes))
    return Layer(texture=texture, alpha=alpha, homographies=homographies, warp=warp)


def _appearance(rng: np.random.Generator, n: int, opt: SyntheticOptions) -> Appearance:
    light = opt.lighting
    return Appearance(
        gains=1 + _smooth(rng, n, 20)[:, 0] * 0.08 * light,
        offsets=_smooth(rng, n, 20)[:, 0] * 6 * light,
        gradients=_smooth(rng, n, 20, 2) * 0.15 * light,
        noise_sigma=opt.noise_sigma,
        jpeg_quality=opt.jpeg_quality,
    )


def make_video(
    seed: int, n_frames: int = 100, height: int = 256, width: int = 256, **options: Any
) -> SyntheticVideo:
    """A random layered scene, the same for the same arguments.

    ``options`` are the fields of :class:`SyntheticOptions` (an unknown name is a
    ``TypeError``). Frames render lazily: ``video.frames`` or ``video.frame(t)``.
    """
    opt = SyntheticOptions(**options)
    if n_frames < 1 or height < 8 or width < 8:
        raise ValueError("a video needs at least one frame of at least 8x8 pixels")
    if not 0 <= opt.exiting_objects <= opt.n_objects:
        raise ValueError("exiting_objects must be between 0 and n_objects")
    rng = np.random.default_rng(seed)
    cams, steady = _camera(rng, n_frames, height, width, opt)
    background, shift = _background(rng, cams, height, width)
    cams, steady = cams @ shift, steady @ shift
    exiting = set(rng.permutation(opt.n_objects)[: opt.exiting_objects].tolist())
    objects = [
        _object(
            rng,
            n_frames,
            height,
            width,
            cams,
            steady,
            i in exiting,
            opt.nonrigid and i % 2 == 1,
            opt,
        )
        for i in range(opt.n_objects)
    ]
    order = rng.permutation(opt.n_objects)  # depth order, back to front
    layers = [background] + [objects[i] for i in order]
    return SyntheticVideo(layers, height, width, _appearance(rng, n_frames, opt), seed)


def make_translation_video(
    seed: int,
    n_frames: int,
    height: int,
    width: int,
    velocity: tuple[float, float],
    noise_sigma: float = 0.0,
) -> SyntheticVideo:
    """A textured plane moving by ``velocity`` ``(dx, dy)`` pixels per frame, nothing else.

    The true flow is ``velocity`` at every pixel of every frame pair.
    """
    rng = np.random.default_rng(seed)
    vx, vy = velocity
    extent = (
        int(np.ceil(width + abs(vx) * n_frames + 8)),
        int(np.ceil(height + abs(vy) * n_frames + 8)),
    )
    texture = _crop(rng, _picture(rng), extent, 1.0)
    origin = (-4 - max(0.0, vx) * n_frames, -4 - max(0.0, vy) * n_frames)
    homographies = np.stack(
        [_translation(origin[0] + vx * t, origin[1] + vy * t) for t in range(n_frames)]
    )
    layer = Layer(texture=texture, alpha=None, homographies=homographies)
    return SyntheticVideo([layer], height, width, Appearance(noise_sigma=noise_sigma), seed)


def write_video(
    video: SyntheticVideo | np.ndarray, path: str | Path, fps: float = 25.0, crf: int = 17
) -> None:
    """Encode ``video`` (or uint8 frames ``[T, H, W, 3]``) as H.264 mp4 (yuv420p) at ``path``.

    Height and width must be even (a yuv420p requirement). ``crf`` is x264's constant rate
    factor: 17 is visually lossless.
    """
    if isinstance(video, SyntheticVideo):
        frames, height, width = video.iter_frames(), video.height, video.width
    else:
        frames, (height, width) = iter(video), video.shape[1:3]
    if height % 2 or width % 2:
        raise ValueError(f"H.264 (yuv420p) needs even dimensions, got {width}x{height}")
    with av.open(str(path), mode="w") as container:
        stream = container.add_stream("h264", rate=Fraction(fps).limit_denominator(1001))
        stream.width, stream.height = width, height
        stream.pix_fmt = "yuv420p"
        stream.options = {"crf": str(crf), "preset": "veryfast"}
        for frame in frames:
            image = av.VideoFrame.from_ndarray(np.ascontiguousarray(frame), format="rgb24")
            container.mux(stream.encode(image))
        container.mux(stream.encode(None))
