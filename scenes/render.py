"""Rendering of synthetic videos with exact ground-truth point tracks: the layer model that
every scene set (``scenes.gentle``, ``scenes.hard``) draws its scenes with.

A video is a stack of 2-D layers drawn back to front: a background and sprites with alpha
masks. Every layer has, per frame, a homography from its *rest* coordinates to image
coordinates and optionally a smooth invertible warp, so any pixel of any frame maps exactly
to a point of the layer's texture and from there to every other frame. A point is occluded
where a nearer layer covers it (alpha > 0.5) or where it lies outside the frame. Lighting
change, sensor noise and JPEG compression alter appearance only.

Coordinates follow DESIGN.md: ``(x, y)`` in pixels, origin at the outer top-left corner, the
centre of pixel ``(col, row)`` at ``(col + 0.5, row + 0.5)``. Rendering conjugates every map
by the half-pixel shift before handing it to OpenCV (whose pixel centres are integers), so the
rendered image of a texture point lies at its ground-truth position; the only rendering error
is OpenCV's 1/32-pixel fixed-point interpolation (at most 1/64 px).

Here: :class:`SyntheticVideo` (``frames``, ``frame(t)``, ``tracks(queries)``,
``sample_tracks(n, rng)``, ``true_flow(t0, t1)``, ``label_map(t)``) with its :class:`Layer`,
:class:`Warp` and :class:`Appearance`; the homography helpers the scene sets build motion
from (:func:`translation`, :func:`rotation`, :func:`linear`, :func:`apply_homography`,
:func:`smooth_curve`); and :func:`write_video` (H.264 mp4 via PyAV).
"""

from __future__ import annotations

import functools
from collections.abc import Iterator
from dataclasses import dataclass, field
from fractions import Fraction
from pathlib import Path

import av
import cv2
import numpy as np
from scipy.ndimage import gaussian_filter1d

_COVER = 0.5  # alpha above which a layer hides what lies behind it


def translation(tx: float, ty: float) -> np.ndarray:
    return np.array([[1.0, 0.0, tx], [0.0, 1.0, ty], [0.0, 0.0, 1.0]])


# Image coordinates -> OpenCV index coordinates (pixel centres at integers) and back.
_TO_INDEX = translation(-0.5, -0.5)
_FROM_INDEX = translation(0.5, 0.5)


def apply_homography(h: np.ndarray, points: np.ndarray) -> np.ndarray:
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


def smooth_curve(rng: np.random.Generator, n: int, sigma: float, dims: int = 1) -> np.ndarray:
    """A stationary random curve ``[n, dims]``: white noise Gaussian-filtered over ``sigma``
    frames, scaled to unit standard deviation (exactly, so short clips move like long ones)."""
    pad = int(4 * sigma) + 1
    noise = rng.standard_normal((n + 2 * pad, dims))
    curve = gaussian_filter1d(noise, sigma, axis=0, truncate=4.0)[pad : pad + n]
    impulse = np.zeros(2 * pad + 1)
    impulse[pad] = 1.0
    return curve / np.linalg.norm(gaussian_filter1d(impulse, sigma, truncate=4.0))


def rotation(theta: float) -> np.ndarray:
    c, s = np.cos(theta), np.sin(theta)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def linear(a: np.ndarray) -> np.ndarray:
    """A 2x2 matrix as a 3x3 homography."""
    h = np.eye(3)
    h[:2, :2] = a
    return h


def shaken_cameras(
    centre: np.ndarray,
    pan: np.ndarray,
    roll: np.ndarray,
    zoom: np.ndarray,
    tilt: np.ndarray,
    jitter: np.ndarray,
    *,
    shake_px: float,
    shake_roll: float,
) -> tuple[np.ndarray, np.ndarray]:
    """``(cams, steady)``, each ``[T, 3, 3]`` world -> image: the steady camera pans by
    ``pan[t]``, rolls by ``roll[t]`` about the image ``centre``, zooms by ``zoom[t]`` and
    tilts slightly (``tilt[t]``, the perspective row); the real one is the steady one shaken
    by ``jitter[t, :2] * shake_px`` pixels and ``jitter[t, 2] * shake_roll`` radians."""
    cams, steady = np.empty((2, len(pan), 3, 3))
    for t in range(len(pan)):
        perspective = np.eye(3)
        perspective[2, :2] = tilt[t]
        lens = linear(np.eye(2) * zoom[t]) @ perspective @ translation(*-(centre + pan[t]))
        steady[t] = translation(*centre) @ rotation(roll[t]) @ lens
        cams[t] = (
            translation(*(centre + jitter[t, :2] * shake_px))
            @ rotation(roll[t] + jitter[t, 2] * shake_roll)
            @ lens
        )
    return cams, steady


def blob_alpha(rng: np.random.Generator, side: int, diameter: float, wobble: float) -> np.ndarray:
    """``[side, side]`` float32 alpha of a star-convex blob of about ``diameter`` px centred
    in the square: ``r(theta)`` with harmonics 2-5 of random phase and of relative amplitude
    up to ``wobble`` / harmonic, antialiased over ~1 px."""
    harmonics = np.arange(2, 6)
    weights = rng.uniform(-wobble, wobble, len(harmonics)) / harmonics
    phases = rng.uniform(0, 2 * np.pi, len(harmonics))
    c = side / 2
    yy, xx = np.mgrid[0:side, 0:side] + 0.5
    theta = np.arctan2(yy - c, xx - c)
    shape = 1 + (weights * np.cos(harmonics * theta[..., None] + phases)).sum(axis=-1)
    radius = shape * (diameter / 2) / (1 + np.abs(weights).sum())
    return np.clip(radius - np.hypot(xx - c, yy - c) + 0.5, 0.0, 1.0).astype(np.float32)


def sprite_homographies(
    cams: np.ndarray,
    world: np.ndarray,
    angle: np.ndarray,
    scale: np.ndarray,
    stretch: np.ndarray,
    side: int,
) -> np.ndarray:
    """``[T, 3, 3]``: frame ``t``'s homography from a ``side``-pixel sprite's texture to the
    image: centred on ``world[t]``, rotated by ``angle[t]``, scaled by ``scale[t]`` and
    sheared by ``stretch[t] = (e, s)`` (``[[1 + e, s], [s, 1 - e]]``), seen by ``cams[t]``."""
    homographies = np.empty((len(world), 3, 3))
    for t, (e, s) in enumerate(stretch):
        deform = np.array([[1 + e, s], [s, 1 - e]])
        homographies[t] = (
            cams[t]
            @ translation(*world[t])
            @ rotation(angle[t])
            @ linear(deform * scale[t])
            @ translation(-side / 2, -side / 2)
        )
    return homographies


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

    @classmethod
    def random(
        cls, rng: np.random.Generator, n: int, side: int, *, sigma: float, amplitude: float
    ) -> Warp:
        """Three modes of periods 0.6-1.5 ``side`` in random headings, their amplitudes
        smooth in time (:func:`smooth_curve` with ``sigma`` frames, ``amplitude`` / gain of
        each mode) and scaled so that the total Lipschitz constant stays at <= 0.3."""
        modes = 3
        periods = side * rng.uniform(0.6, 1.5, (modes, 1))
        headings = rng.uniform(0, 2 * np.pi, (modes, 2))
        frequencies = np.stack([np.cos(headings[:, 0]), np.sin(headings[:, 0])], 1) / periods
        directions = np.stack([np.cos(headings[:, 1]), np.sin(headings[:, 1])], 1)
        gain = 2 * np.pi * np.linalg.norm(frequencies, axis=1)
        amplitudes = smooth_curve(rng, n, sigma, modes) * (amplitude / gain)
        amplitudes *= min(1.0, 0.3 / max(float(np.abs(amplitudes).dot(gain).max()), 1e-12))
        return cls(amplitudes, directions, frequencies, rng.uniform(0, 2 * np.pi, modes))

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
        rest = apply_homography(self.inverses[t], points)
        return rest if self.warp is None else self.warp.apply(rest, t)

    def to_image(self, uv: np.ndarray, t: np.ndarray | int) -> np.ndarray:
        """Image coordinates in frames ``t`` of texture points ``uv`` ``[..., 2]``."""
        rest = uv if self.warp is None else self.warp.invert(uv, t)
        return apply_homography(self.homographies[t], rest)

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
        xy = apply_homography(self.homographies[t], corners)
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
            m = _TO_INDEX @ self.inverses[t] @ _FROM_INDEX @ translation(x0, y0)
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
