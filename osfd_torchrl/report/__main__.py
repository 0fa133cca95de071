"""Entry point: ``python -m osfd_torchrl.report RUN_OR_SWEEP_DIR [--out DIR]``."""

import sys

from ..extras import MissingExtra, require_extra

try:
    require_extra("report", "python -m osfd_torchrl.report")
except MissingExtra as err:
    print(f"error: {err}", file=sys.stderr)
    sys.exit(2)

from .build import main  # noqa: E402 - after the check: it imports matplotlib

sys.exit(main())
