"""``python -m nvc_pin.experiments.report``: :func:`~nvc_pin.experiments.report.command.main`."""

import sys

from .command import main

sys.exit(main())
