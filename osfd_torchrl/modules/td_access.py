"""Fast TensorDict access for per-step hot paths.

tensordict's public ``get``/``set`` re-parse and re-validate every key, which at batch 1 costs as
much as a LIF layer. String keys go through the private ``_get_str``/``_set_str`` (stable within the
pinned tensordict 0.15.x); nested keys take the public path. Callers validate shapes themselves.
"""

from __future__ import annotations

import torch
from tensordict import TensorDictBase
from tensordict.utils import NestedKey

IS_INIT = "is_init"  # TorchRL's InitTracker and value estimators use this literal key


def fast_get(td: TensorDictBase, key: NestedKey) -> torch.Tensor | None:
    """``td.get(key, None)``."""
    return td._get_str(key, None) if isinstance(key, str) else td.get(key, None)


def fast_set(td: TensorDictBase, key: NestedKey, value: torch.Tensor) -> None:
    """``td.set(key, value)`` for a value whose leading dims already equal ``td.batch_size``."""
    if isinstance(key, str):
        td._set_str(key, value, validated=True, inplace=False)
    else:
        td.set(key, value)
