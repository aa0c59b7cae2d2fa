"""Procedural photograph-like textures, deterministic from a random generator.

Photographs have an amplitude spectrum falling roughly as 1/f, regions with sharp edges that
overlap one another at every scale, surfaces with their own grain (gravel, foliage, fabric,
wood) and smooth shading. :func:`photo_like` builds an image the same way, with nothing
downloaded: a *dead leaves* layout (Matheron's model, which reproduces natural images'
scale invariance) of ellipses, polygons and rotated rectangles with power-law sizes, each
filled with a colour of a random low-saturation palette and one of a few *materials*
(fine grain, oriented streaks, blotches or none) drawn from filtered noise; on top, shading
from a low-frequency field and a linear gradient, and a slight optical blur so that edges
are not aliased. Every distance scales with ``scale`` (1 at 256x256 frames), so a texture
made for a larger frame has the same look at the same framing.
"""

from __future__ import annotations

import cv2
import numpy as np
import scipy.fft


def noise_field(
    rng: np.random.Generator,
    shape: tuple[int, int],
    exponent: float,
    anisotropy: tuple[float, float] = (1.0, 0.0),
) -> np.ndarray:
    """A zero-mean, unit-variance random field ``[h, w]`` float32 whose amplitude spectrum
    falls as ``f ** -exponent`` (periodic; 1 is photograph-like, higher is smoother).

    ``anisotropy`` ``(ratio, angle)`` stretches the spectrum: frequencies along ``angle``
    (radians) count ``ratio`` times more, giving streaks across that direction.
    """
    h, w = shape
    fy = scipy.fft.fftfreq(h)[:, None]
    fx = scipy.fft.rfftfreq(w)[None, :]
    ratio, angle = anisotropy
    along = fx * np.cos(angle) + fy * np.sin(angle)
    across = -fx * np.sin(angle) + fy * np.cos(angle)
    f = np.hypot(along * ratio, across)
    f[0, 0] = np.inf  # no mean
    amplitude = np.minimum(f, 0.5) ** -exponent
    amplitude[0, 0] = 0.0
    spectrum = amplitude * (
        rng.standard_normal(amplitude.shape) + 1j * rng.standard_normal(amplitude.shape)
    )
    field = scipy.fft.irfft2(spectrum.astype(np.complex64), s=(h, w), workers=1)
    return (field / max(float(field.std()), 1e-12)).astype(np.float32)


def _smooth_field(rng: np.random.Generator, shape: tuple[int, int], exponent: float) -> np.ndarray:
    """A low-frequency :func:`noise_field`, made at 1/8 of the size and enlarged (cheap)."""
    h, w = shape
    small = noise_field(rng, (max(h // 8, 8), max(w // 8, 8)), exponent)
    return cv2.resize(small, (w, h), interpolation=cv2.INTER_CUBIC)


def palette(rng: np.random.Generator, n: int) -> np.ndarray:
    """``n`` RGB colours ``[n, 3]`` in 0..255 of one scene: hues around one or two main
    hues, mostly low saturation, values from dark to bright (as in outdoor photographs)."""
    main = rng.uniform(0, 180, 2)
    hue = (main[rng.integers(0, 2, n)] + rng.normal(0, 12, n)) % 180
    saturation = np.clip(rng.beta(1.6, 3.0, n) * 255, 0, 255)
    value = np.clip(rng.beta(2.2, 1.8, n) * 255, 20, 255)
    hsv = np.stack([hue, saturation, value], axis=1).astype(np.uint8)[None]
    return cv2.cvtColor(hsv, cv2.COLOR_HSV2RGB)[0].astype(np.float32)


_VERTICES = 16  # per shape


def _shapes(rng: np.random.Generator, centres: np.ndarray, radii: np.ndarray) -> np.ndarray:
    """Vertices ``[n, _VERTICES, 2]`` of random shapes of about ``radii``: ellipses,
    star-convex polygons (3-8 corners; the rest of the vertices repeat the last) and
    rotated rectangles (man-made things have straight edges), in proportion 4:3.5:2.5."""
    n = len(radii)
    kind = rng.choice(3, n, p=[0.4, 0.35, 0.25])
    theta = np.broadcast_to(np.linspace(0, 2 * np.pi, _VERTICES, endpoint=False), (n, _VERTICES))
    aspect = rng.uniform(0.3, 1.0, (n, 1))
    local = np.stack([np.cos(theta), np.sin(theta) * aspect], axis=2)  # ellipses
    corners = rng.integers(3, 9, n)
    star = np.sort(rng.uniform(0, 2 * np.pi, (n, _VERTICES)), axis=1)
    rank = np.minimum(np.arange(_VERTICES), corners[:, None] - 1)
    star = np.take_along_axis(star, rank, axis=1)
    reach = np.take_along_axis(rng.uniform(0.5, 1.0, (n, _VERTICES)), rank, axis=1)
    polygon = np.stack([np.cos(star) * reach, np.sin(star) * reach], axis=2)
    local = np.where((kind == 1)[:, None, None], polygon, local)
    box = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]], float)[
        np.arange(_VERTICES) * 4 // _VERTICES
    ]
    box = box * np.stack([np.ones(n), rng.uniform(0.05, 0.8, n)], axis=1)[:, None, :]
    local = np.where((kind == 2)[:, None, None], box, local)
    angle = rng.uniform(0, np.pi, n)
    c, s = np.cos(angle)[:, None], np.sin(angle)[:, None]
    x, y = local[..., 0] * radii[:, None], local[..., 1] * radii[:, None]
    return centres[:, None, :] + np.stack([x * c - y * s, x * s + y * c], axis=2)


def photo_like(rng: np.random.Generator, width: int, height: int, scale: float = 1.0) -> np.ndarray:
    """A photograph-like texture, float32 RGB ``[height, width, 3]`` in 0..255."""
    shape = (height, width)
    colours = palette(rng, int(rng.integers(6, 12)))
    n_materials = 4
    # Start from a smooth coloured field so nothing is ever flat.
    base = _smooth_field(rng, shape, 1.6)
    image = np.empty((height, width, 3), np.uint8)
    mix = np.clip(base * 0.35 + 0.5, 0, 1)[..., None]
    image[:] = np.clip(colours[0] * (1 - mix) + colours[1] * mix, 0, 255).astype(np.uint8)
    material = np.zeros(shape, np.uint8)
    # Dead leaves: radii with density ~ r^-3 between r_min and r_max, drawn back to front.
    # Random order, covering every point a few times over, so large regions are cut by
    # smaller ones in front and small ones by larger ones.
    r_min = 5.0 * scale
    r_max = max(min(0.35 * min(width, height), 120 * scale), 2 * r_min)
    mean_area = 2 * np.pi * r_min**2 * np.log(r_max / r_min)
    count = int(min(rng.uniform(2.5, 4.0) * width * height / mean_area, 40_000))
    u = rng.random(count)
    radii = (r_min**-2 - u * (r_min**-2 - r_max**-2)) ** -0.5
    centres = rng.uniform([0, 0], [width, height], (count, 2))
    # A shape's colour: a palette colour pulled toward the scene's smooth layout at its centre
    # (regions of a photograph share a colour: sky, lawn, a wall).
    col, row = np.clip(centres.astype(int), 0, [width - 1, height - 1]).T
    layout = image[row, col].astype(np.float32)
    pull = rng.uniform(0.2, 0.8, (count, 1))
    fills = layout * pull + colours[rng.integers(0, len(colours), count)] * (1 - pull)
    fills *= rng.normal(1.0, 0.1, (count, 1))
    kinds = rng.integers(0, n_materials, count)
    shift = 4  # sub-pixel vertices: 1/16 px
    outlines = np.round(_shapes(rng, centres, radii) * (1 << shift)).astype(np.int32)
    for points, colour, m in zip(outlines, np.clip(fills, 0, 255).tolist(), kinds.tolist(),
                                 strict=True):  # fmt: skip
        cv2.fillPoly(image, [points], colour, lineType=cv2.LINE_AA, shift=shift)
        cv2.fillPoly(material, [points], m, lineType=cv2.LINE_8, shift=shift)
    out = image.astype(np.float32)
    # Materials: multiplicative grain of each region's kind.
    grain = np.zeros(shape, np.float32)
    strengths = (0.0, rng.uniform(0.1, 0.3), rng.uniform(0.1, 0.35), rng.uniform(0.08, 0.25))
    fields = (
        None,
        noise_field(rng, shape, 0.6),  # fine grain: gravel, sand, foliage
        noise_field(rng, shape, 0.9, (rng.uniform(4, 10), rng.uniform(0, np.pi))),  # streaks
        noise_field(rng, shape, 1.3),  # blotches
    )
    for m, (field, strength) in enumerate(zip(fields, strengths, strict=True)):
        if field is not None:
            inside = material == m
            grain[inside] = field[inside] * strength
    out *= np.clip(1 + grain, 0.2, 2.0)[..., None]
    # Shading: low-frequency light and a linear gradient (sky to ground, window light).
    light = 1 + _smooth_field(rng, shape, 2.2) * rng.uniform(0.06, 0.18)
    direction = rng.normal(size=2)
    direction /= np.linalg.norm(direction)
    yy, xx = np.mgrid[0:height, 0:width].astype(np.float32)
    ramp = ((xx / width - 0.5) * direction[0] + (yy / height - 0.5) * direction[1]) * 2
    light *= 1 + ramp * rng.uniform(0.0, 0.2)
    out *= light[..., None]
    blur = rng.uniform(0.4, 0.9) * scale
    out = cv2.GaussianBlur(out, (0, 0), blur)
    return np.clip(out, 0, 255).astype(np.float32)
