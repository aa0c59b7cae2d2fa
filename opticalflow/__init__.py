"""Dense optical flow, below both the track assist and the model: the engines that compute
it (``engines``), the on-disk store that keeps a video's flow (``store``) and what every
consumer reads it through (``fields``: the ``VideoFlow`` protocol and bilinear sampling at
pixel centres). Pure numpy/OpenCV/zarr; imports no other package of the project.

Coordinates follow DESIGN.md: image points are ``(x, y)`` in pixels with the origin at the
outer top-left corner, so the centre of pixel ``(col, row)`` is ``(col + 0.5, row + 0.5)``.
"""
