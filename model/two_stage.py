"""Two-stage tracking (issue 13, item 3): the flow for where a point goes, TAP-Net's global
match to re-find it once the flow has lost it, a learned refiner against the query's look.

1. **Flow stage** (``opticalflow.chains``): each query chained along the video's flow both
   ways from its query frame, every step checked forward-backward.
2. **Global match**: TAP-Net as published (``model.network.TapNet``: cost volume of the
   query's feature against every frame, per-frame position and occlusion heads) gives an
   independent position per frame. The chain jumps to it only where the flow lost the point
   (a failed check since the last re-find), the lost chain is still inside the image, and
   TAP-Net says the point is visible and its match resembles the query more than where the
   flow went, by :data:`REFIND_MARGIN`. The chain is then run again with those anchors.
3. **Refiner** (``model.refiner``) on TAP-Net's features at the model's resolution, started
   from the chain: the flow stage's occlusion as a logit of ``+-PRIOR_LOGIT`` and an
   uncertainty logit of ``-PRIOR_LOGIT``, with :data:`CONTEXT` per frame (what the chain
   knows: its forward-backward error, whether it has lost the point, how far the query
   frame is). Untrained, it returns that start exactly.

The stages are separate methods (:meth:`TwoStagePredictor.features`, :meth:`initialise`,
:meth:`refine`, :meth:`output`) so training (``model.refiner_training``) starts the refiner
from the same initialisation on cached features and flow, and the benchmark reads TAP-Net's
match, the initialisation and the refined tracks from one pass.

:class:`TwoStagePredictor` has :class:`model.tapnet.TapNetPredictor`'s contract, plus the
video's flow (any ``opticalflow.fields.VideoFlow``, such as the stored ``FlowStore``); without it,
the flow is computed here with ``opticalflow.engines``'s engine (held in memory: fine for clips,
pass the stored flow for long videos).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
import torch

from model.config import RefinerConfig
from model.cost_volume import sample_query_features
from model.refiner import Estimate, Refiner, query_windows, sample_windows
from model.tapnet import TapNetPredictor
from opticalflow.chains import FlowTracks, chain_flow
from opticalflow.engines import DEFAULT_ENGINE, flows_in_memory, get_engine
from opticalflow.fields import ArrayFlow, VideoFlow

REFIND_MARGIN = 0.5
"""Cosine similarity (features are unit vectors) by which TAP-Net's match must resemble the
query more than the chain's lost position does before the chain jumps there. Chosen with the
shipped TAP-Net on development scenes (seeds 100-107 gentle, 100-105 hard, 24 frames, none
an evaluation or training seed): ``first``-query AJ against the chain with the check was
-0.3 / -4.0 (gentle / hard) at 0.1, +0.4 / -1.5 at 0.3 and +0.8 / 0 at 0.5, where on the
hard scenes nothing was re-found: a weak global match must be very sure to beat the flow."""
PRIOR_LOGIT = 2.0
"""The flow stage's occlusion verdict as a logit for the refiner: sigmoid(2) = 88 %, sure
but not certain; the uncertainty starts at ``-PRIOR_LOGIT`` (88 % within ``uncertain_px``)."""


CONTEXT = ("log1p(forward-backward error px)", "lost by the flow", "log1p(frames from query)")
"""The refiner's per-frame context (``RefinerConfig.context`` of them), from the chain: the
error of the step into the frame; 1 where a check failed between the query frame and this
one since the chain last jumped to an anchor; the distance in frames to the query frame."""


@dataclass(frozen=True, eq=False)
class Start:
    """The first two stages for ``N`` queries, at the model's resolution: the refiner's
    start ``estimate`` (positions ``[1, N, T, 2]`` model px, occlusion and uncertainty logits
    ``[1, N, T]``), its ``context`` ``[1, N, T, len(CONTEXT)]``, the queries' feature
    ``windows`` ``[1, N, K, D]``, and TAP-Net's own ``matched`` positions ``[1, N, T, 2]``
    with where it says ``seen`` (visible) ``[1, N, T]``."""

    estimate: Estimate
    context: torch.Tensor
    windows: torch.Tensor
    matched: torch.Tensor
    seen: torch.Tensor


def chain_context(chained: FlowTracks, query_frames: np.ndarray) -> np.ndarray:
    """:data:`CONTEXT` ``[N, T, 3]`` float32 of a chain and its queries' frames ``[N]``."""
    n, n_frames = chained.inconsistent.shape
    lost = np.zeros((n, n_frames), bool)
    for delta in (1, -1):
        running = np.zeros(n, bool)
        for t in range(n_frames) if delta == 1 else range(n_frames - 1, -1, -1):
            away = (t - query_frames) * delta > 0
            running = away & ~chained.anchored[:, t] & (running | chained.inconsistent[:, t])
            lost[away, t] = running[away]
    distance = np.abs(np.arange(n_frames)[None] - query_frames[:, None])
    return np.stack([np.log1p(chained.error), lost, np.log1p(distance)], -1).astype(np.float32)


class TwoStagePredictor:
    """Track query points with the flow, TAP-Net's global match and the refiner.

    Args:
        tapnet: the global stage (features and heads); default the shipped checkpoint.
        refiner: default an untrained one (which returns the first two stages exactly).
        flow_engine: ``opticalflow.engines`` engine for videos given without flow.
    """

    def __init__(
        self,
        tapnet: TapNetPredictor | None = None,
        refiner: Refiner | None = None,
        flow_engine: str = DEFAULT_ENGINE,
    ) -> None:
        self.tapnet = tapnet or TapNetPredictor()
        net = self.tapnet.model.config
        if refiner is None:
            config = RefinerConfig(net.feature_channels, net.stride, resolution=net.resolution)
            refiner = Refiner(config)
        c = refiner.config
        if (c.feature_channels, c.stride, c.resolution, c.context) != (
            net.feature_channels,
            net.stride,
            net.resolution,
            len(CONTEXT),
        ):
            raise ValueError(f"the refiner ({c}) does not read this TAP-Net's features ({net})")
        self.refiner = refiner.to(self.tapnet.device).eval()
        self.flow_engine = flow_engine
        self.name = f"two-stage:{self.tapnet.name}"

    def compute_flow(self, frames: np.ndarray) -> ArrayFlow:
        """Forward and backward flow of every consecutive pair, in memory."""
        return ArrayFlow(*flows_in_memory(frames, get_engine(self.flow_engine), (1,))[1])

    @torch.no_grad()
    def predict(
        self,
        frames: np.ndarray,
        queries: np.ndarray,
        flow: VideoFlow | None = None,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Track each query through every frame.

        Args:
            frames: ``[T, H, W, 3]`` uint8 RGB (or an object with that ``shape`` whose slices
                are such arrays), as ``TapNetPredictor.predict``.
            queries: ``[N, 3]`` as ``(t, x, y)``: frame index (rounded) and image pixels.
            flow: the video's flow at ``H x W`` (``forward`` / ``backward`` ``[T-1, H, W,
                2]``, and its ``skips`` for the flow stage to choose from,
                ``opticalflow.chains.chain_flow``); :meth:`compute_flow` when ``None``.

        Returns:
            points ``[N, T, 2]`` float32 ``(x, y)`` image pixels, occluded ``[N, T]`` bool and
            confidence ``[N, T]`` float32: P(visible) times P(within ``uncertain_px``);
            ``occluded`` is ``confidence < 0.5``.
        """
        if not hasattr(frames, "shape"):
            frames = np.asarray(frames)
        size = frames.shape[1:3]
        flow = flow if flow is not None else self.compute_flow(frames)
        features = self.features(frames)
        start = self.initialise(features, flow, queries, size)
        return self.output(self.refine(features, start), size)

    @torch.no_grad()
    def features(self, frames: np.ndarray) -> torch.Tensor:
        """TAP-Net's features ``[1, T, D, h, w]`` of every frame, chunk by chunk with their
        temporal context, as ``TapNetPredictor`` computes them."""
        n_frames, step = len(frames), self.tapnet.chunk_frames
        starts = range(0, n_frames, step)
        chunks = [self.tapnet._features(frames, a, min(n_frames, a + step)) for a in starts]
        return torch.cat(chunks, dim=1)

    @torch.no_grad()
    def initialise(
        self,
        features: torch.Tensor,
        flow: VideoFlow,
        queries: np.ndarray,
        size: tuple[int, int],
    ) -> Start:
        """The flow stage (with the flow's skips to choose from) and the global match
        (:class:`Start`) for ``queries`` ``[N, 3]`` ``(t, x, y)`` in pixels of ``size``
        ``(H, W)`` frames, the flow's size."""
        n_frames = features.shape[1]
        height, width = size
        queries = np.asarray(queries, dtype=np.float64).reshape(-1, 3).copy()
        queries[:, 0] = np.clip(np.round(queries[:, 0]), 0, n_frames - 1)
        scale = np.array([self.tapnet.size / width, self.tapnet.size / height])
        local = self._tensor(queries * [1, *scale])[None]  # [1, N, 3], (x, y) model px

        # 1. The flow stage and the global match; 2. re-found where the flow lost the point.
        query_features, matched, seen = self._global_match(features, local)
        chained = chain_flow(flow.forward, flow.backward, queries, skips=flow.skips)
        better = self._refinds(features, query_features, matched, chained.points * scale)
        trusted = seen[0].cpu().numpy() & better & ~chained.outside
        anchors = matched[0].cpu().numpy().astype(np.float64) / scale
        chained = chain_flow(flow.forward, flow.backward, queries, anchors, trusted, flow.skips)

        positions = self._tensor(chained.points * scale)[None]  # [1, N, T, 2] model px
        occluded = self._tensor(chained.occluded.astype(np.float32))[None]  # [1, N, T]
        estimate = (
            positions,
            (2 * occluded - 1) * PRIOR_LOGIT,
            torch.full_like(occluded, -PRIOR_LOGIT),
        )
        context = self._tensor(chain_context(chained, queries[:, 0].astype(int)))[None]
        windows = query_windows(features, local, self.refiner.config)
        return Start(estimate, context, windows, matched, seen)

    def refine(self, features: torch.Tensor, start: Start) -> Estimate:
        """The refiner's final estimate from ``start`` (with gradients when enabled)."""
        return self.refiner(features, start.windows, start.estimate, start.context)[-1]

    def output(
        self, estimate: Estimate, size: tuple[int, int]
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """An estimate at the model's resolution as :meth:`predict` returns it, in pixels
        of ``size`` ``(H, W)`` frames."""
        positions, occlusion, uncertainty = estimate
        scale = np.array([self.tapnet.size / size[1], self.tapnet.size / size[0]])
        confidence = torch.sigmoid(-occlusion[0]) * torch.sigmoid(-uncertainty[0])
        points = positions[0].detach().cpu().numpy() / scale
        confidence = confidence.detach().cpu().numpy()
        return points.astype(np.float32), confidence < 0.5, confidence.astype(np.float32)

    def _tensor(self, values: np.ndarray) -> torch.Tensor:
        return torch.as_tensor(values, dtype=torch.float32, device=self.tapnet.device)

    def _global_match(
        self, features: torch.Tensor, local: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """TAP-Net on features ``[1, T, D, h, w]`` for queries ``local`` ``[1, N, 3]``
        (model px): query features ``[1, N, D]``, its match ``[1, N, T, 2]`` (model px) and
        where it says visible ``[1, N, T]`` bool, tracked ``chunk_frames`` at a time."""
        query_features = sample_query_features(features, local, (self.tapnet.size,) * 2)
        step = self.tapnet.chunk_frames
        chunks = [features[:, a : a + step] for a in range(0, features.shape[1], step)]
        tracked = [self.tapnet.model.track(chunk, query_features) for chunk in chunks]
        matched = torch.cat([p for p, _ in tracked], dim=2)
        seen = torch.cat([o for _, o in tracked], dim=2) < 0
        return query_features, matched, seen

    def _refinds(
        self,
        features: torch.Tensor,
        query_features: torch.Tensor,
        matched: torch.Tensor,
        lost_at: np.ndarray,
    ) -> np.ndarray:
        """``[N, T]`` bool: TAP-Net's match resembles the query by :data:`REFIND_MARGIN`
        more than the chain's position ``lost_at`` ``[N, T, 2]`` (model px) does."""
        similar = self._similarity(features, query_features, matched)
        chain = self._similarity(features, query_features, self._tensor(lost_at)[None])
        return (similar > chain + REFIND_MARGIN)[0].cpu().numpy()

    def _similarity(
        self, features: torch.Tensor, query_features: torch.Tensor, positions: torch.Tensor
    ) -> torch.Tensor:
        """Cosine similarity ``[1, N, T]`` of each query's feature ``[1, N, D]`` with the
        features ``[1, T, D, h, w]`` sampled at ``positions`` ``[1, N, T, 2]`` model px."""
        point = dataclasses.replace(self.refiner.config, radius=0)
        sampled = sample_windows(features, positions, point)[..., 0, :]  # [1, N, T, D]
        return torch.einsum("bntd,bnd->bnt", sampled, query_features)
