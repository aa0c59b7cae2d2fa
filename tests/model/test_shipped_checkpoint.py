"""The shipped checkpoint tracks: on held-out synthetic videos it follows the ground truth.

A guard on the file in ``model/checkpoints`` (the service's default model), not on the
training code: a checkpoint that failed to load, or a bad one swapped in, would pass every
other test. The videos use seeds from the held-out evaluation range (``EVAL_SEED_BASE``,
never trained on); queries are each track's first visible frame, as in TAP-Vid's ``first``
mode. ``benchmarks/tapnet_eval.py`` measures the same model on 50 such videos.
"""

from __future__ import annotations

import numpy as np
import torch

from model.tapnet import TapNetPredictor
from model.training import EVAL_SEED_BASE
from scenes.gentle import make_video

SIZE, N_FRAMES, N_TRACKS = 256, 24, 16


def test_the_shipped_checkpoint_follows_held_out_synthetic_tracks() -> None:
    torch.set_num_threads(1)
    predictor = TapNetPredictor()
    errors, still = [], []
    for i in range(2):
        video = make_video(EVAL_SEED_BASE + i, N_FRAMES, SIZE, SIZE)
        truth = video.sample_tracks(N_TRACKS, np.random.default_rng(i), query_frame=0)
        visible = ~truth.occluded  # [N, T]
        assert visible[:, 0].all()  # queried where they are visible
        points, _, _ = predictor.predict(video.frames, truth.queries)
        distance = np.linalg.norm(points - truth.points, axis=-1)
        errors.append(distance[visible])
        standing = np.linalg.norm(truth.points - truth.points[:, :1], axis=-1)
        still.append(standing[visible])
    error, baseline = np.concatenate(errors), np.concatenate(still)
    # Pixels at 256x256, against a point that never moves (these scenes move gently). The
    # checkpoint the shipped one replaced (AJ 10 on the held-out set) fails all three.
    assert np.median(error) < 4.0, np.median(error)
    assert np.median(error) < 0.8 * np.median(baseline), (np.median(error), np.median(baseline))
    assert np.mean(error < 8.0) > 0.75, np.mean(error < 8.0)
