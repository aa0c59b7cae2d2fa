"""``python -m server.cli``: the same as the ``tapvid-annotator`` console script."""

import sys

from server.cli.main import main

sys.exit(main())
