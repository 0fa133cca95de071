"""The project's own exceptions: the ways a training run stops on purpose.

``python -m osfd_torchrl.train`` prints each as a single ``error: ...`` line (no traceback):
a ``ConfigError`` exits with status 2 (a usage error: nothing was trained), a ``NonFiniteError``
with status 1 (the run started and went numerically wrong), a ``RunWriteError`` with status 1 (a file of
the run could not be written: a full disk, a read-only directory; the file it replaces is intact), and
``Interrupted`` (Ctrl-C, SIGTERM) with 130 / 143, saying where the run resumes from.
"""

from __future__ import annotations


class ConfigError(ValueError):
    """A value or a combination of options that cannot work; the message says why in one line.

    Value errors read ``<key>=<value>: <what is allowed>`` (``training.validate.validate_config``).
    """


class NonFiniteError(FloatingPointError):
    """A NaN or an infinity in a collected batch or a loss (``check_finite``); names the key and where."""


class RunWriteError(OSError):
    """A run directory's file could not be written whole (``training.run_dir.replace_atomically``); the
    file it would have replaced is unchanged. The message names the file and the system's reason."""


class Interrupted(BaseException):
    """SIGTERM (a cluster's stop, ``kill``) turned into an exception, so that training stops as at Ctrl-C:
    through the ``finally`` blocks (the run lock, the collector), with one line instead of a traceback."""
