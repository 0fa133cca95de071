"""The project's own exceptions: the two ways a training run stops on purpose.

``python -m osfd_torchrl.train`` prints either one as a single ``error: ...`` line (no traceback):
a ``ConfigError`` exits with status 2 (a usage error: nothing was trained), a ``NonFiniteError``
with status 1 (the run started and went numerically wrong).
"""

from __future__ import annotations


class ConfigError(ValueError):
    """A value or a combination of options that cannot work; the message says why in one line.

    Value errors read ``<key>=<value>: <what is allowed>`` (``training.validate.validate_config``).
    """


class NonFiniteError(FloatingPointError):
    """A NaN or an infinity in a collected batch or a loss (``check_finite``); names the key and where."""
