"""Which training code a run was made by: a digest of the sources that decide what a run computes.

Outcomes per seed are chaotic and deterministic (the same command gives the same numbers on one code
version, and other numbers after an unrelated change of floating-point order), so a study pools only runs
of one training code: ``run.json`` records ``training_code`` and the report refuses a cell that mixes two.
The digest covers the neuron, the networks, the envs, the learners, the training loop and its checks; not
the reports, NIR export, the configs (the run's ``config.yaml`` holds every value) or the tests.
"""

from __future__ import annotations

import functools
import hashlib
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1]
TRAINING_AREAS = ("spiking", "modules", "models", "envs", "energy", "algorithms", "training")
TRAINING_FILES = ("train.py", "errors.py", "extras.py")
SUFFIXES = (".py", ".cpp", ".h", ".lay")


def training_sources() -> list[Path]:
    """The files the digest reads, sorted by their path inside the package."""
    files = [PACKAGE / f for f in TRAINING_FILES]
    for area in TRAINING_AREAS:
        files += [p for p in (PACKAGE / area).rglob("*") if p.suffix in SUFFIXES and "__pycache__" not in p.parts]
    return sorted(files, key=lambda p: p.relative_to(PACKAGE).as_posix())


@functools.cache
def training_code_digest() -> str:
    """``sha256:`` and 16 hex digits of every training source's path and bytes (the same on any checkout
    of the same code, installed or not)."""
    h = hashlib.sha256()
    for path in training_sources():
        h.update(path.relative_to(PACKAGE).as_posix().encode() + b"\0" + path.read_bytes() + b"\0")
    return "sha256:" + h.hexdigest()[:16]
