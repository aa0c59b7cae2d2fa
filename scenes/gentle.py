"""The gentle scene set: today's synthetic videos, deterministic from a seed.

Tests, benchmarks, the demo project and model training need videos whose true motion is known
exactly. A gentle scene is a background (a photograph or texture shipped with scikit-image,
seen through a slowly moving, shaking camera) and sprites cut from photographs with random
blob-shaped masks, drawn with ``scenes.render``'s layer model. The footage-like set is
``scenes.hard``.

Entry points: :func:`make_video` (random scene from a seed, knobs in
:class:`SyntheticOptions`) and :func:`make_translation_video` (a textured plane translating at
a known velocity).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np
import skimage.data

from scenes.render import (
    Appearance,
    Layer,
    SyntheticVideo,
    Warp,
    apply_homography,
    blob_alpha,
    shaken_cameras,
    smooth_curve,
    sprite_homographies,
    translation,
)

# Photographs and textures of skimage.data that ship with the wheel (no download needed).
COLOR_PHOTOS: tuple[str, ...] = (
    "astronaut",
    "coffee",
    "chelsea",
    "rocket",
    "immunohistochemistry",
)
GRAY_TEXTURES: tuple[str, ...] = ("brick", "grass", "gravel", "camera", "moon")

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
    pan = drift * np.arange(n)[:, None] + smooth_curve(rng, n, 20, 2) * 6 * k * motion
    roll = smooth_curve(rng, n, 25)[:, 0] * 0.03 * motion
    zoom = np.exp(smooth_curve(rng, n, 25)[:, 0] * 0.05 * motion)
    tilt = smooth_curve(rng, n, 25, 2) * 1e-4 / k * motion
    jitter = smooth_curve(rng, n, 0.8, 3) * shake
    centre = np.array([width / 2, height / 2])
    return shaken_cameras(centre, pan, roll, zoom, tilt, jitter, shake_px=1.5 * k, shake_roll=0.002)


def _background(
    rng: np.random.Generator, cams: np.ndarray, height: int, width: int
) -> tuple[Layer, np.ndarray]:
    """A background covering everything the cameras see, and the world shift that makes
    world coordinates its texture coordinates (right-multiply the cameras by it)."""
    corners = np.array([[0, 0], [width, 0], [0, height], [width, height]], float)
    seen = apply_homography(np.linalg.inv(cams)[:, None], corners[None]).reshape(-1, 2)
    margin = 4.0
    low = seen.min(axis=0) - margin
    size = np.ceil(seen.max(axis=0) + margin - low).astype(int)
    shift = translation(*low)
    texture = _backdrop(rng, (int(size[0]), int(size[1])))
    return Layer(texture=texture, alpha=None, homographies=cams @ shift), shift


def _sprite(rng: np.random.Generator, diameter: float) -> tuple[np.ndarray, np.ndarray]:
    """A blob-shaped cut-out of a random picture: texture ``[s, s, 3]`` and alpha ``[s, s]``."""
    side = int(np.ceil(diameter)) + 4
    picture = _picture(rng)
    # The most textured of a few random crops: flat sprites teach a tracker nothing.
    crops = [_crop(rng, picture, (side, side), rng.uniform(0.25, 0.6)) for _ in range(4)]
    texture = max(crops, key=lambda c: float(cv2.Laplacian(c.mean(axis=2), cv2.CV_32F).var()))
    alpha = blob_alpha(rng, side, diameter, 0.25)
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
    path += smooth_curve(rng, n, 15, 2) * 4 * k * opt.object_speed
    # ``path`` is where the steady camera sees the object; it shakes with the real one.
    world = apply_homography(np.linalg.inv(steady), path)
    spin = rng.uniform(-0.015, 0.015) * opt.object_speed
    angle = rng.uniform(0, 2 * np.pi) + spin * np.arange(n)
    angle += smooth_curve(rng, n, 15)[:, 0] * 0.1 * opt.object_speed
    scale = np.exp(smooth_curve(rng, n, 20)[:, 0] * 0.1)
    stretch = smooth_curve(rng, n, 12, 2) * 0.08 if nonrigid else np.zeros((n, 2))
    homographies = sprite_homographies(cams, world, angle, scale, stretch, side)
    warp = Warp.random(rng, n, side, sigma=12, amplitude=0.1) if nonrigid else None
    return Layer(texture=texture, alpha=alpha, homographies=homographies, warp=warp)


def _appearance(rng: np.random.Generator, n: int, opt: SyntheticOptions) -> Appearance:
    light = opt.lighting
    return Appearance(
        gains=1 + smooth_curve(rng, n, 20)[:, 0] * 0.08 * light,
        offsets=smooth_curve(rng, n, 20)[:, 0] * 6 * light,
        gradients=smooth_curve(rng, n, 20, 2) * 0.15 * light,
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
        [translation(origin[0] + vx * t, origin[1] + vy * t) for t in range(n_frames)]
    )
    layer = Layer(texture=texture, alpha=None, homographies=homographies)
    return SyntheticVideo([layer], height, width, Appearance(noise_sigma=noise_sigma), seed)
