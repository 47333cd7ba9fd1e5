"""``python -m tools.report``: :func:`~tools.report.command.main`."""

import sys

from .command import main

sys.exit(main())
