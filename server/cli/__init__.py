"""The ``tapvid-annotator`` command line (``python -m server.cli``, console script
``server.cli.main:main``).

- ``main``: the argument parser and the commands of serve, worker, users, projects, members,
  videos, the demo, backup and restore, settings and training.
- ``datasets``: the ``export``, ``import`` and ``stats`` commands.
- ``demo``: the demo project behind ``make demo``.
- ``run_here``: run a committed job in this process with a progress bar, and add a video
  file that way.

This package re-exports nothing: import from the module.
"""
