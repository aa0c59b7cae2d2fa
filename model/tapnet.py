"""User-facing TAP-Net inference: any frame size in, tracks in image coordinates out.

:class:`TapNetPredictor` resizes frames to the model's square resolution, runs the network
under ``torch.no_grad`` in eval mode, and maps positions back. Coordinates follow DESIGN.md:
``(x, y)`` pixels with the origin at the outer top-left corner, so resizing a ``W x H``
frame to ``S x S`` maps ``(x, y)`` to ``(x S / W, y S / H)`` exactly (``cv2.resize`` is
pixel-centre aligned).

Long videos are processed ``chunk_frames`` at a time so memory stays bounded: a first pass
computes features only for chunks holding query frames and samples the query features, a
second computes each chunk's features again (but the first query chunk's, kept from the
first pass) and tracks every query through it. Each chunk carries ``config.shift_units``
frames of context on either side, the temporal receptive field of the backbone, so chunked
and unchunked predictions are the same.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

import cv2
import numpy as np
import torch

from model.checkpoint import DEFAULT_CHECKPOINT, load_model
from model.cost_volume import sample_query_features
from model.network import TapNet


class TapNetPredictor:
    """Track query points through a video with a trained TAP-Net.

    Args:
        checkpoint_path: a weights file (``model.checkpoint.save_weights``); default the
            shipped ``model/checkpoints/tapnet_small.pt``.
        device: ``"cuda"``, ``"cpu"``, ...; default CUDA when present.
        chunk_frames: frames per backbone pass (memory grows linearly with it).
        model: use this network instead of loading a checkpoint (tests).

    Attributes ``name`` and ``checkpoint_sha256`` say which weights made a prediction (the
    file's stem and the SHA-256 of its bytes; ``None`` for a ``model`` passed in), the
    provenance the service stores with its suggestions and scores.
    """

    def __init__(
        self,
        checkpoint_path: str | Path | None = None,
        device: str | None = None,
        chunk_frames: int = 32,
        model: TapNet | None = None,
    ) -> None:
        self.device = torch.device(device or ("cuda" if torch.cuda.is_available() else "cpu"))
        self.name: str = "tapnet (in memory)"
        self.checkpoint_sha256: str | None = None
        if model is None:
            path = Path(checkpoint_path or DEFAULT_CHECKPOINT)
            model, self.meta = load_model(path, self.device)
            self.name = f"tapnet:{path.stem}"
            self.checkpoint_sha256 = hashlib.sha256(path.read_bytes()).hexdigest()
        else:
            self.meta = {}
        self.model = model.to(self.device).eval()
        self.chunk_frames = chunk_frames
        self.size = model.config.resolution
        self.context = model.config.shift_units

    def _video(self, frames: np.ndarray, start: int, stop: int) -> torch.Tensor:
        """Frames ``[start, stop)`` resized: ``[1, stop - start, 3, S, S]`` in [-1, 1]."""
        size = (self.size, self.size)
        resized = np.stack(
            [cv2.resize(f, size, interpolation=cv2.INTER_AREA) for f in frames[start:stop]]
        )  # [t, S, S, 3] uint8
        video = torch.from_numpy(np.ascontiguousarray(resized.transpose(0, 3, 1, 2)))
        return (video.to(self.device).float() / 127.5 - 1)[None]

    def _features(self, frames: np.ndarray, start: int, stop: int) -> torch.Tensor:
        """Features of frames ``[start, stop)`` ``[1, stop - start, D, h, w]``, computed
        with ``context`` extra frames on each side."""
        lo = max(0, start - self.context)
        hi = min(len(frames), stop + self.context)
        features = self.model.features(self._video(frames, lo, hi))
        return features[:, start - lo : stop - lo]

    @torch.no_grad()
    def predict(
        self, frames: np.ndarray, queries: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Track each query through every frame.

        Args:
            frames: ``[T, H, W, 3]`` uint8 RGB: an array, or any object with that ``shape``
                whose slices ``frames[a:b]`` are such arrays (frames decoded on demand, so a
                long full-size video need not be in memory at once).
            queries: ``[N, 3]`` as ``(t, x, y)``: frame index (rounded) and image pixels.

        Returns:
            points ``[N, T, 2]`` float32 as ``(x, y)`` image pixels, occluded ``[N, T]`` bool,
            confidence ``[N, T]`` float32: the predicted probability that the point is
            visible (``occluded`` is ``confidence < 0.5``).
        """
        if not hasattr(frames, "shape"):
            frames = np.asarray(frames)
        n_frames, height, width = frames.shape[:3]
        queries = np.asarray(queries, dtype=np.float64).reshape(-1, 3)
        scale = np.array([self.size / width, self.size / height])
        t = np.clip(np.round(queries[:, 0]), 0, n_frames - 1).astype(np.int64)
        xy = queries[:, 1:] * scale  # [N, 2] at model resolution
        starts = range(0, n_frames, self.chunk_frames)

        query_features = torch.zeros(
            len(queries), self.model.config.feature_channels, device=self.device
        )
        # Query chunks go last to first and the first of them is kept for the second pass,
        # which starts there or before: one backbone pass fewer, one chunk more in memory.
        kept_start, kept = None, None
        for start in reversed(starts):
            stop = min(n_frames, start + self.chunk_frames)
            here = np.flatnonzero((t >= start) & (t < stop))
            if len(here) == 0:
                continue
            local = np.concatenate([t[here, None] - start, xy[here]], axis=1)  # [n, 3]
            local = torch.as_tensor(local, dtype=torch.float32, device=self.device)[None]
            feats = self._features(frames, start, stop)
            query_features[here] = sample_query_features(feats, local, (self.size,) * 2)[0]
            kept_start, kept = start, feats

        positions, logits = [], []
        for start in starts:
            stop = min(n_frames, start + self.chunk_frames)
            if start == kept_start:
                feats, kept = kept, None
            else:
                feats = self._features(frames, start, stop)
            p, o = self.model.track(feats, query_features[None])
            positions.append(p[0])  # [N, t, 2]
            logits.append(o[0])  # [N, t]
        points = torch.cat(positions, dim=1).cpu().numpy() / scale  # [N, T, 2] image pixels
        confidence = torch.sigmoid(-torch.cat(logits, dim=1)).cpu().numpy()  # [N, T]
        return points.astype(np.float32), confidence < 0.5, confidence.astype(np.float32)
