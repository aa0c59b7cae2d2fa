"""Synthetic scene sets with exact ground truth, shared by tests, the track assist's
benchmarks, the model's training and evaluation, and the demo project (which is why they are
a package of their own: ``model`` and ``server`` use them without importing ``assist``).

``scenes.render``: the layer model every scene is drawn with (``SyntheticVideo``) and
``write_video``. ``scenes.gentle``: today's gentle set (slow camera, a few sprites).

``scenes.hard``: footage-like scenes (fast pans, shake, rotating and scaling occluders, points
leaving and re-entering the frame, motion blur, lighting change, noise, an optional codec
round trip) on procedurally generated photograph-like textures (``scenes.texture``);
``scenes.codecs`` encodes frames as H.264, VP9 or MPEG-4 part 2 and decodes them back.
"""
