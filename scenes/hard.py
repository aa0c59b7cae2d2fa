"""The hard scene set: synthetic videos that look and move like handheld footage, with exact
ground truth, deterministic from a seed.

Today's scenes (``scenes.gentle``) move gently; trackers tuned on them fall apart on real
video (issues #13 and #15). A scene here has the same structure and conventions (layers
drawn back to front, each with a homography per frame from its rest coordinates to image
coordinates, :class:`scenes.render.SyntheticVideo` for the ground truth), with:

* **textures**: photograph-like, made procedurally (``scenes.texture``), nothing downloaded
  and none of the photographs the gentle set and the shipped model were made from;
* **camera**: fast pans (velocity a smooth random process, peaks capped at 10 px/frame at
  256x256), roll, zoom and perspective tilt, and shake of ~1.5 px per frame;
* **sprites** (5-8): textured cut-outs that rotate (up to ~3 degrees per frame), grow and
  shrink, some deform non-rigidly, pass in front of each other and wander out of the frame
  and back in (some follow the camera as a filmed subject does, the others stay in the world
  and are swept by the pans);
* **motion blur**: the motion is modelled at ``SUB`` steps per frame and each frame averages
  the renders over the shutter interval (``shutter`` 0.5: half the frame interval); the
  ground truth is at the middle of the exposure (the frame's own time);
* **lighting**: global gain drift and an auto-exposure step, white-balance drift, a moving
  brightness gradient and vignetting; **noise** of 2-5 grey levels; optionally a **codec
  round trip** (``codec="h264"``, ``"vp9"`` or ``"mpeg4"``, ``scenes.codecs``).

Each scene is redrawn (from the same seed, deterministically) until the share of occluded
frames over its sampled tracks lies in ``occlusion`` (default 18-23 %, so that tracks
sampled from a video average 15-26 % of their frames hidden): a scene whose points are
never hidden tests nothing, one where they are mostly hidden tests little.

Coordinates follow DESIGN.md: ``(x, y)`` in pixels, origin at the outer top-left corner,
the centre of pixel ``(col, row)`` at ``(col + 0.5, row + 0.5)``. :func:`make_video`
returns a :class:`HardVideo`, a :class:`~scenes.render.SyntheticVideo` whose
``tracks``/``sample_tracks``/``label_map``/``true_flow`` describe the frames' own times and
whose ``frame(t)``/``frames`` are the blurred, lit, noisy (and compressed) frames, so every
consumer of the gentle set can take either.

**Seed split.** :data:`EVAL_SEEDS` (0-999,999) are for benchmarks, :data:`VALIDATION_SEEDS`
(1,000,000-1,999,999) for picking checkpoints, and training uses seeds from
:data:`TRAIN_SEED_BASE` (10**9) up; :func:`split` names a seed's split. Seeds also enter
the random generator together with a constant of this set, so hard seed ``s`` and gentle
seed ``s`` share nothing.

Sizes in use: 256x256 for the model (24 and 100 frames), 640x360 for the annotator
benchmark (100 frames). Distances scale with ``min(height, width) / 256``.
"""

from __future__ import annotations

import functools
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.ndimage import gaussian_filter1d

from scenes.codecs import CODECS, round_trip
from scenes.render import (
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
from scenes.texture import photo_like

SUB = 8  # motion steps per frame interval (motion blur samples come from these)
EVAL_SEEDS = range(0, 1_000_000)
VALIDATION_SEEDS = range(1_000_000, 2_000_000)
TRAIN_SEED_BASE = 10**9
_STREAM = 0x4A52_4453  # mixed into every seed: the hard set's own random stream
_MAX_PAN = 10.0  # px per frame at 256x256, the fastest pan
_MAX_TRIES = 12  # scene redraws towards the occlusion range
_MAX_SHUTTER = (SUB // 2 - 1) * 2 / SUB  # 0.75: the widest exposure the steps can sample


def split(seed: int) -> str:
    """``"eval"``, ``"validation"`` or ``"train"``: the split ``seed`` belongs to; a seed
    between the validation seeds and :data:`TRAIN_SEED_BASE` belongs to none
    (``ValueError``)."""
    if seed in EVAL_SEEDS:
        return "eval"
    if seed in VALIDATION_SEEDS:
        return "validation"
    if seed >= TRAIN_SEED_BASE:
        return "train"
    raise ValueError(f"seed {seed} is in no split")


@dataclass(frozen=True)
class HardOptions:
    """Knobs of :func:`make_video`; strengths are relative (1 = default, 0 = off)."""

    n_objects: int | None = None  # sprites; None: 5-8, drawn from the seed
    pan: float = 1.0  # fast pans, peaks at 10 px/frame at 256x256
    camera_motion: float = 1.0  # roll, zoom and perspective tilt
    shake: float = 1.0  # camera jitter, ~1.5 px at 256x256
    object_speed: float = 1.0  # sprite translation, rotation and scaling
    nonrigid: bool = True  # every other sprite stretches and warps smoothly
    shutter: float = 0.5  # exposure over frame interval, 0-0.75: motion blur; 0 = none
    lighting: float = 1.0  # gain, exposure step, white balance, gradient, vignetting
    noise: float = 1.0  # sensor noise, relative to a per-video 2-5 grey levels
    codec: str | None = None  # round trip through this codec (a key of scenes.codecs.CODECS)
    quality: float | None = None  # the codec's quality (None: its default)
    occlusion: tuple[float, float] | None = (0.18, 0.23)  # redraw until inside; None: never


# -- motion -------------------------------------------------------------------------------


def _capped(velocity: np.ndarray, cap: float) -> np.ndarray:
    speed = np.linalg.norm(velocity, axis=1, keepdims=True)
    return velocity * np.minimum(1.0, cap / np.maximum(speed, 1e-12))


def _camera(
    rng: np.random.Generator, n: int, height: int, width: int, opt: HardOptions
) -> tuple[np.ndarray, np.ndarray]:
    """World -> image homographies ``[n, 3, 3]`` at ``SUB`` steps per frame, with shake and
    without it (``steady``)."""
    k = min(height, width) / 256
    frames = SUB  # samples per frame interval
    # Whip pans back and forth: a smooth velocity, its integral high-passed so the camera
    # keeps looking at about the same place over a long clip (as a handheld operator does).
    velocity = smooth_curve(rng, n, 6 * frames, 2) * rng.uniform(1.5, 3.0) * k
    velocity = _capped(velocity * opt.pan, _MAX_PAN * k * opt.pan)
    pan = np.cumsum(velocity, axis=0) / frames
    pan -= gaussian_filter1d(pan, 30 * frames, axis=0, mode="nearest")
    motion = opt.camera_motion
    roll = smooth_curve(rng, n, 12 * frames)[:, 0] * 0.15 * motion
    push = rng.uniform(-0.004, 0.004) * np.arange(n) / frames
    zoom = np.exp((smooth_curve(rng, n, 15 * frames)[:, 0] * 0.12 + push) * motion)
    tilt = smooth_curve(rng, n, 25 * frames, 2) * 1.5e-4 / k * motion
    jitter = smooth_curve(rng, n, 0.8 * frames, 3) * opt.shake
    centre = np.array([width / 2, height / 2])
    return shaken_cameras(centre, pan, roll, zoom, tilt, jitter, shake_px=1.5 * k, shake_roll=0.003)


def _background(
    rng: np.random.Generator, cams: np.ndarray, height: int, width: int
) -> tuple[np.ndarray, np.ndarray]:
    """A texture covering everything the cameras see, and the world shift that makes world
    coordinates its texture coordinates (right-multiply the cameras by it)."""
    corners = np.array([[0, 0], [width, 0], [0, height], [width, height]], float)
    seen = apply_homography(np.linalg.inv(cams)[:, None], corners[None]).reshape(-1, 2)
    low = seen.min(axis=0) - 4.0
    size = np.ceil(seen.max(axis=0) + 4.0 - low).astype(int)
    scale = min(height, width) / 256
    return photo_like(rng, int(size[0]), int(size[1]), scale), translation(*low)


def _sprite(rng: np.random.Generator, diameter: float, scale: float) -> tuple[np.ndarray, ...]:
    """A textured cut-out: texture ``[s, s, 3]`` and alpha ``[s, s]`` (a star-convex blob,
    antialiased over ~1 px)."""
    side = int(np.ceil(diameter)) + 4
    texture = photo_like(rng, side, side, scale * rng.uniform(0.5, 1.0))
    alpha = blob_alpha(rng, side, diameter, 0.3)
    return texture, alpha


def _wander(
    rng: np.random.Generator, n: int, height: int, width: int, margin: float, speed: float
) -> np.ndarray:
    """A path ``[n, 2]`` (``SUB`` steps per frame) that drifts with a smoothly changing
    velocity and, once more than ``margin`` beyond the frame, is pulled back in: it leaves
    the frame now and then and comes back."""
    velocity = smooth_curve(rng, n, 12 * SUB, 2) * speed + rng.normal(0, speed, 2)
    position = np.array([width, height]) * rng.uniform(0.15, 0.85, 2)
    low, high = np.array([-margin, -margin]), np.array([width + margin, height + margin])
    path = np.empty((n, 2))
    pull = np.zeros(2)
    for j in range(n):
        excess = np.minimum(position - low, 0) + np.maximum(position - high, 0)
        pull = np.where(excess != 0, pull - excess * 0.02 / SUB, pull * (1 - 0.05 / SUB))
        position = position + (velocity[j] + pull) / SUB
        path[j] = position
    return path


def _object(
    rng: np.random.Generator,
    n: int,
    height: int,
    width: int,
    cams: np.ndarray,
    steady: np.ndarray,
    nonrigid: bool,
    opt: HardOptions,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, Warp | None]:
    """One sprite: texture, alpha, homographies ``[n, 3, 3]`` and warp (``SUB`` per frame)."""
    k = min(height, width) / 256
    diameter = min(height, width) * rng.uniform(0.2, 0.5)
    texture, alpha = _sprite(rng, diameter, k)
    side = alpha.shape[0]
    v = opt.object_speed
    path = _wander(rng, n, height, width, 0.3 * diameter, rng.uniform(0.5, 3.0) * k * v)
    if rng.random() < 0.5:  # a subject the camera follows: its path is in the steady view
        world = apply_homography(np.linalg.inv(steady), path)
    else:  # a thing in the world, swept by the pans
        world = apply_homography(np.linalg.inv(steady[0]), path)
    time = np.arange(n) / SUB
    angle = rng.uniform(0, 2 * np.pi) + rng.uniform(-0.05, 0.05) * v * time
    angle += smooth_curve(rng, n, 12 * SUB)[:, 0] * 0.25 * v
    growth = rng.uniform(-0.006, 0.006) * v * time
    scale = np.exp(np.clip(smooth_curve(rng, n, 15 * SUB)[:, 0] * 0.15 * v + growth, -0.5, 0.5))
    stretch = smooth_curve(rng, n, 10 * SUB, 2) * 0.08 if nonrigid else np.zeros((n, 2))
    homographies = sprite_homographies(cams, world, angle, scale, stretch, side)
    warp = Warp.random(rng, n, side, sigma=10 * SUB, amplitude=0.12) if nonrigid else None
    return texture, alpha, homographies, warp


# -- appearance ---------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class Look:
    """Photometric changes per frame, none of which moves a point: ``value * gains[t] *
    white[t] * (1 + gradients[t] . ((x, y) / (W, H) - 1/2)) * vignette(x, y) +
    offsets[t]``, then Gaussian noise of ``noise_sigma`` grey levels and rounding.
    ``gains``/``offsets`` ``[T]``, ``white`` ``[T, 3]`` (per channel), ``gradients``
    ``[T, 2]``; ``vignette`` darkens the corners by that fraction."""

    gains: np.ndarray
    offsets: np.ndarray
    white: np.ndarray
    gradients: np.ndarray
    vignette: float
    noise_sigma: float


def _look(rng: np.random.Generator, n: int, opt: HardOptions) -> Look:
    light = opt.lighting
    t = np.arange(n)
    gains = 1 + smooth_curve(rng, n, 15)[:, 0] * 0.12 * light
    if rng.random() < 0.5:  # auto-exposure adapting over a few frames
        step = rng.choice([-1, 1]) * rng.uniform(0.08, 0.2) * light
        gains *= 1 + step / (1 + np.exp(-(t - rng.uniform(0.2, 0.8) * n) / 2.0))
    return Look(
        gains=gains,
        offsets=smooth_curve(rng, n, 20)[:, 0] * 6 * light,
        white=1 + smooth_curve(rng, n, 25, 3) * 0.04 * light,
        gradients=smooth_curve(rng, n, 20, 2) * 0.25 * light,
        vignette=rng.uniform(0.0, 0.3) * light,
        noise_sigma=rng.uniform(2.0, 5.0) * opt.noise,
    )


# -- the video ----------------------------------------------------------------------------


class HardVideo(SyntheticVideo):
    """A hard scene: ground truth (``tracks``, ``sample_tracks``, ``label_map``,
    ``true_flow``) at the frames' own times, from the layers of :class:`SyntheticVideo`;
    frames blurred over the shutter, lit, noisy and, with a ``codec``, compressed.

    ``fine`` is the same scene at ``SUB`` motion steps per frame (frame ``t`` is step
    ``t * SUB + SUB // 2``); ``taps`` the steps, relative to that one, averaged into a frame.
    """

    def __init__(
        self,
        fine: SyntheticVideo,
        look: Look,
        taps: np.ndarray,
        options: HardOptions,
        seed: int,
    ) -> None:
        n_frames = fine.n_frames // SUB
        centres = np.arange(n_frames) * SUB + SUB // 2
        layers = [_at(layer, centres) for layer in fine.layers]
        super().__init__(layers, fine.height, fine.width, seed=seed)
        self.fine = fine
        self.look = look
        self.taps = taps
        self.options = options

    def _exposed(self, t: int) -> np.ndarray:
        """Frame ``t`` before any codec, uint8 ``[H, W, 3]``."""
        centre = t * SUB + SUB // 2
        image = np.zeros((self.height, self.width, 3), np.float32)
        for tap in self.taps:
            image += self.fine.frame(int(centre + tap))
        image /= len(self.taps)
        look = self.look
        col = (np.arange(self.width, dtype=np.float32) + 0.5) / self.width - 0.5
        row = (np.arange(self.height, dtype=np.float32) + 0.5) / self.height - 0.5
        gx, gy = look.gradients[t]
        gain = 1 + gy * row[:, None] + gx * col[None, :]
        gain *= 1 - look.vignette * (col[None, :] ** 2 + row[:, None] ** 2) * 2
        image *= (gain * look.gains[t])[..., None] * look.white[t].astype(np.float32)
        image += look.offsets[t]
        if look.noise_sigma > 0:
            rng = np.random.default_rng([_STREAM, self.seed, t])
            image += rng.standard_normal(image.shape, dtype=np.float32) * look.noise_sigma
        return np.clip(np.rint(image), 0, 255).astype(np.uint8)

    def frame(self, t: int) -> np.ndarray:
        """Frame ``t`` as uint8 RGB ``[H, W, 3]`` (with a codec: of the decoded video)."""
        if not 0 <= t < self.n_frames:
            raise IndexError(f"frame {t} is outside 0..{self.n_frames - 1}")
        if self.options.codec is not None:
            return self.frames[t]
        return self._exposed(t)

    def iter_frames(self) -> Iterator[np.ndarray]:
        if self.options.codec is not None:
            return iter(self.frames)
        return (self._exposed(t) for t in range(self.n_frames))

    @functools.cached_property
    def frames(self) -> np.ndarray:
        """All frames, uint8 ``[T, H, W, 3]`` (rendered on first access, then kept)."""
        raw = (self._exposed(t) for t in range(self.n_frames))
        if self.options.codec is None:
            return np.stack(list(raw))
        return round_trip(raw, self.options.codec, self.options.quality)

    def occluded_share(self, n: int = 512) -> float:
        """Mean share of occluded frames of ``n`` tracks sampled as :meth:`sample_tracks`
        does (from eight query frames, so it renders only eight label maps)."""
        rng = np.random.default_rng([_STREAM, self.seed, 1])
        frames = np.linspace(0, self.n_frames - 1, 8).round().astype(int)
        shares = [
            self.sample_tracks(n // len(frames), rng, query_frame=int(t)).occluded.mean()
            for t in frames
        ]
        return float(np.mean(shares))


def _at(layer: Layer, steps: np.ndarray) -> Layer:
    """``layer`` at the motion ``steps`` only."""
    warp = layer.warp
    if warp is not None:
        warp = Warp(warp.amplitudes[steps], warp.directions, warp.frequencies, warp.phases)
    return Layer(layer.texture, layer.alpha, layer.homographies[steps], warp)


def _draw(
    seed: int, attempt: int, n_frames: int, height: int, width: int, opt: HardOptions
) -> HardVideo:
    rng = np.random.default_rng([_STREAM, seed, attempt])
    n = n_frames * SUB
    cams, steady = _camera(rng, n, height, width, opt)
    texture, shift = _background(rng, cams, height, width)
    cams, steady = cams @ shift, steady @ shift
    layers = [Layer(texture=texture, alpha=None, homographies=cams)]
    count = opt.n_objects if opt.n_objects is not None else int(rng.integers(5, 9))
    for i in range(count):  # drawn in random depth order
        texture, alpha, homographies, warp = _object(
            rng, n, height, width, cams, steady, opt.nonrigid and i % 2 == 1, opt
        )
        layers.append(Layer(texture=texture, alpha=alpha, homographies=homographies, warp=warp))
    reach = int(round(opt.shutter * SUB / 2))
    taps = np.arange(-reach, reach + 1)
    fine = SyntheticVideo(layers, height, width, seed=seed)
    return HardVideo(fine, _look(rng, n_frames, opt), taps, opt, seed)


def make_video(
    seed: int, n_frames: int = 24, height: int = 256, width: int = 256, **options: Any
) -> HardVideo:
    """A hard scene, the same for the same arguments.

    ``options`` are the fields of :class:`HardOptions` (an unknown name is a ``TypeError``).
    With ``occlusion`` set, scenes are drawn from ``(seed, 0)``, ``(seed, 1)``, ... until
    :meth:`HardVideo.occluded_share` lies in that range (after ``_MAX_TRIES`` draws, the
    closest is kept).
    """
    opt = HardOptions(**options)
    if n_frames < 2 or height < 16 or width < 16:
        raise ValueError("a hard scene needs at least two frames of at least 16x16 pixels")
    if opt.codec is not None and opt.codec not in CODECS:
        raise ValueError(f"unknown codec {opt.codec!r}: expected one of {sorted(CODECS)}")
    if not 0 <= opt.shutter <= _MAX_SHUTTER:
        # The exposure's motion steps must lie within the frame's own interval.
        raise ValueError(f"shutter must be between 0 and {_MAX_SHUTTER} of the frame interval")
    best: tuple[float, HardVideo] | None = None
    for attempt in range(_MAX_TRIES if opt.occlusion else 1):
        video = _draw(seed, attempt, n_frames, height, width, opt)
        if opt.occlusion is None:
            return video
        low, high = opt.occlusion
        share = video.occluded_share()
        miss = max(low - share, share - high, 0.0)
        if best is None or miss < best[0]:
            best = (miss, video)
        if miss == 0:
            break
    assert best is not None
    return best[1]
