"""What the project's small command-line tools share (``python -m osfd_torchrl.evaluate``,
``python -m osfd_torchrl.export``): argparse errors as one line, checked number arguments."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable


class OneLineParser(argparse.ArgumentParser):
    """``argparse.ArgumentParser`` whose errors are one line ``error: ... (see <prog> --help)``, exit 2."""

    def error(self, message: str):
        print(f"error: {message} (see {self.prog} --help)", file=sys.stderr)
        sys.exit(2)


def positive_int(text: str) -> int:
    """An argparse type: an integer >= 1, written plainly."""
    try:
        value = int(text)
    except ValueError:
        value = 0
    if value < 1 or str(value) != text.strip():
        raise argparse.ArgumentTypeError(f"{text!r}: an integer >= 1")
    return value


def checked(convert: Callable[[str], float], ok: Callable[[float], bool], allowed: str) -> Callable[[str], float]:
    """An argparse type: ``convert(text)`` where ``ok`` accepts it, else an error naming ``allowed``."""

    def parse(text: str):
        try:
            value = convert(text)
        except ValueError:
            value = None
        if value is None or not ok(value):
            raise argparse.ArgumentTypeError(f"{text!r}: {allowed}")
        return value

    return parse
