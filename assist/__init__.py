"""Track assist: keyframe grammar, keyframes -> dense track, optical flow and the solver.

Pure numpy/OpenCV; never imports ``server``. Coordinates follow DESIGN.md: image points are
``(x, y)`` in pixels with the origin at the outer top-left corner, so the centre of pixel
``(col, row)`` is ``(col + 0.5, row + 0.5)``.
"""
