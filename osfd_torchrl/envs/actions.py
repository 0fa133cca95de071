"""What is wrong with a discrete action that an env refuses: the words its error names it with."""

from __future__ import annotations

import numpy as np
import torch


def not_one_hot(action: torch.Tensor | np.ndarray) -> str:
    """``" that is not one-hot: row i is [...]"`` for the first row of ``action`` ``[..., n]`` that is not
    one 1 among 0s (with how many such rows), ``""`` when every row is one-hot."""
    a = np.asarray(action.detach().cpu() if isinstance(action, torch.Tensor) else action)
    if a.ndim == 0 or a.shape[-1] == 0:
        return ""
    rows = a.reshape(-1, a.shape[-1])
    bad = np.flatnonzero(~(((rows == 0) | (rows == 1)).all(-1) & (rows.sum(-1) == 1)))
    if not len(bad):
        return ""
    return f" that is not one-hot: row {bad[0]} is {rows[bad[0]].tolist()}" + \
        (f" ({len(bad)} such rows)" if len(bad) > 1 else "")
