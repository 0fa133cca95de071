"""Entry point: ``python -m osfd_torchrl.report RUN_OR_SWEEP_DIR [--out DIR]``."""

import sys

from .build import main

sys.exit(main())
