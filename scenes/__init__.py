"""Synthetic scene sets with exact ground truth, shared by the track assist's benchmarks and
the model's training and evaluation.

``scenes.hard``: footage-like scenes (fast pans, shake, rotating and scaling occluders, points
leaving and re-entering the frame, motion blur, lighting change, noise, an optional codec
round trip) on procedurally generated photograph-like textures (``scenes.texture``);
``scenes.codecs`` encodes frames as H.264, VP9 or MPEG-4 part 2 and decodes them back.
Today's gentle set stays in ``assist.synthetic``.
"""
