"""Checkpoints that load with ``torch.load(..., weights_only=True)``: nothing in a run directory is
unpickled into code, so a crafted ``checkpoint.pt`` cannot run anything on ``resume``.

``checkpoint.pt`` holds the learner's state dict, the counters and the torch / numpy / python RNG
states as tensors and plain lists and numbers. With ``checkpoint.replay_buffer=true`` the replay
buffer's items go to their own file, ``replay_buffer.<frames>.<token>.pt``: the stored tensors
(``storage[:len]``, plain tensors in nested dicts) and the writer's cursor and write count as ints;
no TorchRL ``dumps`` (its metadata is pickled).

Write order, so that a SIGKILL anywhere leaves a checkpoint and the buffer it names:
1. the buffer to a temp file, renamed to a name no other checkpoint uses;
2. ``checkpoint.pt`` to a temp file, renamed over the old one; it names its buffer file and the
   item count, cursor and write count that file must have;
3. the buffer files no checkpoint names any more are removed.
On load, a buffer file that disagrees with its checkpoint is an error, never silently accepted.

Files load onto the CPU (``map_location="cpu"``) and are copied into the learner's own tensors, on
whatever device it runs: a run trained on cuda resumes on a CPU-only machine and the other way round.
Where CUDA was in use, its generators' states are saved too, and restored where the same number of
CUDA devices is present.
"""

from __future__ import annotations

import pickle
import random
import secrets
import zipfile
from pathlib import Path

import numpy as np
import torch
from omegaconf import OmegaConf
from tensordict import TensorDict

from ..errors import ConfigError
from .run_dir import replace_atomically

CHECKPOINT = "checkpoint.pt"
# model keys that say how a run computes, not which network it is: a checkpoint moves between them freely
_IMPLEMENTATION_KEYS = ("backend", "synapse_backend")
REPLAY_PREFIX = "replay_buffer."
FORMAT = 2  # 1: the pickled format of earlier versions (numpy RNG objects, TorchRL buffer dumps)


def rng_state() -> dict:
    kind, keys, pos, has_gauss, gauss = np.random.get_state()
    version, internal, gauss_next = random.getstate()
    state = {"torch": torch.get_rng_state(),
             "numpy": {"kind": str(kind), "keys": torch.from_numpy(keys.astype(np.int64)), "pos": int(pos),
                       "has_gauss": int(has_gauss), "gauss": float(gauss)},
             "python": {"version": int(version), "state": list(internal), "gauss_next": gauss_next}}
    if torch.cuda.is_available() and torch.cuda.is_initialized():  # device=cuda: exploration draws there
        state["cuda"] = torch.cuda.get_rng_state_all()
    return state


def set_rng_state(state: dict) -> None:
    torch.set_rng_state(state["torch"])
    n = state["numpy"]
    np.random.set_state((n["kind"], n["keys"].numpy().astype(np.uint32), n["pos"], n["has_gauss"], n["gauss"]))
    p = state["python"]
    random.setstate((p["version"], tuple(p["state"]), p["gauss_next"]))
    cuda = state.get("cuda")
    if cuda and torch.cuda.is_available() and len(cuda) == torch.cuda.device_count():
        torch.cuda.set_rng_state_all(cuda)


class CheckpointRefused(Exception):
    """``load_tensors`` would not or could not read a file: ``pickled`` (it holds more than tensors and
    plain values: refused unread) or not; ``why``: the one line that says so."""

    def __init__(self, pickled: bool, why: str) -> None:
        super().__init__(why)
        self.pickled, self.why = pickled, why


def load_tensors(path: Path):
    """``torch.load(path, map_location="cpu", weights_only=True)`` (a cuda run's file loads anywhere);
    ``CheckpointRefused`` where the file holds anything else or cannot be read. Callers word the error."""
    try:
        return torch.load(path, map_location="cpu", weights_only=True)
    except pickle.UnpicklingError as err:
        lines = [ln.strip() for ln in str(err).splitlines() if ln.strip()]
        why = next((ln for ln in lines if "GLOBAL" in ln or "Unsupported" in ln), lines[-1] if lines else "")
        raise CheckpointRefused(True, why) from None
    except (RuntimeError, EOFError, OSError, ValueError, zipfile.BadZipFile) as err:
        first = str(err).strip().splitlines()[0] if str(err).strip() else ""
        raise CheckpointRefused(False, f"{type(err).__name__}: {first}") from None


def safe_load(path: Path) -> dict:
    """``torch.load(weights_only=True)``; anything else in the file is refused with one line."""
    try:
        state = load_tensors(path)
    except CheckpointRefused as err:
        if err.pickled:
            raise ConfigError(f"resume: {path} holds more than tensors and plain values, refused unread "
                              f"(torch.load weights_only=True: {err.why}); checkpoints of versions before format "
                              f"{FORMAT} (pickled RNG state) cannot be resumed") from None
        raise ConfigError(f"resume: {path} is not a readable checkpoint ({err.why})") from None
    if not isinstance(state, dict) or state.get("format") != FORMAT:
        got = state.get("format", 1) if isinstance(state, dict) else type(state).__name__
        raise ConfigError(f"resume: {path} has checkpoint format {got}, this version reads format {FORMAT} "
                          "(start the run anew)")
    return state


def model_identity(cfg) -> dict[str, object]:
    """What a checkpoint records of the network it holds: ``algo.name`` and every ``model.*`` key of the
    run's config (resolved) but the implementation choices (``backend``, ``synapse_backend``)."""
    model = OmegaConf.to_container(cfg.model, resolve=True)
    ident = {"algo.name": str(cfg.algo.name)}
    ident.update({f"model.{k}": v for k, v in sorted(model.items()) if k not in _IMPLEMENTATION_KEYS})
    return ident


def check_identity(state: dict, cfg, path: Path, config: str = "config.yaml") -> None:
    """``ConfigError`` where the checkpoint ``state`` (read from ``path``) was written for another network
    than ``cfg`` describes, naming every key that differs; a checkpoint written before it recorded its model
    (no ``model`` entry) is checked by its tensors' shapes alone."""
    saved = state.get("model")
    if not isinstance(saved, dict):
        return
    mine = model_identity(cfg)
    differ = [k for k in sorted(set(saved) | set(mine)) if saved.get(k, "absent") != mine.get(k, "absent")]
    if differ:
        has = ", ".join(f"{k}={saved.get(k, 'absent')}" for k in differ)
        want = ", ".join(f"{k}={mine.get(k, 'absent')}" for k in differ)
        raise ConfigError(f"{path}: the checkpoint of another model ({has}); {config} says {want}")


def _tensors(tree, prefix: str = ""):
    if isinstance(tree, dict):
        for k, v in tree.items():
            yield from _tensors(v, f"{prefix}.{k}" if prefix else str(k))
    elif isinstance(tree, torch.Tensor):
        yield prefix, tree


def check_finite_weights(state: dict, path: Path) -> None:
    """``ConfigError`` naming the first tensor of the learner's state (weights, optimizer moments) that
    holds a NaN or an infinity: such a checkpoint would act, train and export garbage without a word."""
    for name, t in _tensors(state.get("learner", {}), "learner"):
        if t.is_floating_point() and not bool(torch.isfinite(t).all()):
            bad = int((~torch.isfinite(t)).sum())
            raise ConfigError(f"{path}: non-finite weights in {name} ({bad} of {t.numel()} values NaN or inf): "
                              "refused (a run diverged or the file was altered)")


def check_fits(expected: dict, saved: dict, path: Path, config: str = "the run's config") -> None:
    """``ConfigError`` naming the first tensor of ``saved`` whose shape differs from ``expected``'s (a state
    dict of the networks ``config`` builds), or a tensor one has and the other lacks: a plain line instead
    of torch's (or tensordict's) error, which names neither the full key nor both shapes."""
    mine = {k: tuple(t.shape) for k, t in _tensors(expected)}
    theirs = {k: tuple(t.shape) for k, t in _tensors(saved)}
    for k in sorted(set(mine) & set(theirs)):
        if mine[k] != theirs[k]:
            raise ConfigError(f"{path}: {k} has shape {list(theirs[k])}, {config} builds {list(mine[k])}")
    missing, extra = sorted(set(mine) - set(theirs)), sorted(set(theirs) - set(mine))
    if missing or extra:
        parts = ([f"lacks {', '.join(missing[:3])}" + (f" and {len(missing) - 3} more" if len(missing) > 3 else "")]
                 if missing else []) + ([f"has {', '.join(extra[:3])}" + (f" and {len(extra) - 3} more"
                                                                           if len(extra) > 3 else "")]
                                        if extra else [])
        raise ConfigError(f"{path}: {' and '.join(parts)}, which the networks {config} builds do not")


def load_error_line(err: Exception) -> str:
    """The line of a ``load_state_dict`` error that names the parameter (torch puts it after a header line
    ``Error(s) in loading state_dict for X:``), with the error's type."""
    lines = [ln.strip() for ln in str(err).strip().splitlines() if ln.strip()]
    specific = next((ln for ln in lines[1:] if ln), lines[0] if lines else "")
    return f"{type(err).__name__}: {specific}" if specific else type(err).__name__


def _save(obj: dict, path: Path, point: str, frames: int) -> None:
    replace_atomically(path, lambda f: torch.save(obj, f), point=point, frames=frames)


def save_replay(run_dir: Path, buffer, frames: int) -> dict:
    """The buffer's items and writer cursor to a new file; returns what the checkpoint records of it."""
    n = len(buffer)
    data = buffer.storage[:n].clone().to_dict() if n else {}
    writer = buffer.writer.state_dict()
    meta = {"file": f"{REPLAY_PREFIX}{frames}.{secrets.token_hex(4)}.pt", "frames": int(frames), "items": n,
            "cursor": int(writer["_cursor"]), "write_count": int(writer["_write_count"])}
    _save({"format": FORMAT, **meta, "data": data}, Path(run_dir) / meta["file"], "replay_dump", frames)
    return meta


def _key_names(keys) -> set[str]:
    return {".".join(k) if isinstance(k, tuple) else str(k) for k in keys}


def check_replay_keys(stored, replay_keys, state_keys, path: Path) -> None:
    """A buffer file holds the keys this learner stores: a key it does not store, or a state key it lacks (a
    buffer of another state layout, e.g. the per-layer ``lif_v0``.. keys of versions before the packed
    ``lif_v``), would otherwise fail deep inside the storage's next write."""
    stored, wanted, state = _key_names(stored), _key_names(replay_keys), _key_names(state_keys)
    unknown, missing = sorted(stored - wanted - {"index"}), sorted(state - stored)  # index: the buffer's own
    if unknown or missing:
        raise ConfigError(f"resume: the replay buffer {path.name} does not hold this run's keys (stored but not "
                          f"read: {unknown or 'none'}; state keys missing: {missing or 'none'}; this version stores "
                          f"{sorted(wanted)}): it was written by a version with another state layout; resume the run "
                          "with the version that wrote it (the run directory is left as it was)")


def load_replay(run_dir: Path, buffer, meta: dict, replay_keys=None, state_keys=()) -> None:
    name = str(meta.get("file", ""))
    if Path(name).name != name or not name.startswith(REPLAY_PREFIX):
        raise ConfigError(f"resume: {CHECKPOINT} names the replay buffer file {name!r}, not one this run writes")
    path = Path(run_dir) / name
    if not path.exists():
        raise ConfigError(f"resume: {path} (the replay buffer of {CHECKPOINT}) is missing")
    state = safe_load(path)
    data = state.get("data", {})
    lengths = sorted({len(v) for v in _leaves(data)})
    fields = ("frames", "items", "cursor", "write_count")
    if any(state.get(k) != meta[k] for k in fields) or lengths != ([meta["items"]] if meta["items"] else []):
        held = "/".join(map(str, lengths)) or "0"
        raise ConfigError(f"resume: the replay buffer {path.name} holds {held} items (frames {state.get('frames')}, "
                          f"cursor {state.get('cursor')}, written {state.get('write_count')}) but {CHECKPOINT} "
                          f"expects {meta['items']} (frames {meta['frames']}, cursor {meta['cursor']}, written "
                          f"{meta['write_count']})")
    n = meta["items"]
    items = TensorDict(data, batch_size=[n]) if n else None
    if items is not None and replay_keys is not None:
        check_replay_keys(items.keys(True, True), replay_keys, state_keys, path)
    if n > buffer.storage.max_size:
        raise ConfigError(f"resume: the replay buffer {path.name} holds {n} items, more than algo.buffer_size="
                          f"{buffer.storage.max_size}")
    if items is not None:
        buffer.extend(items)  # items back at indices 0..n-1, as they were stored
    buffer.writer.load_state_dict({"_cursor": meta["cursor"], "_write_count": meta["write_count"]})
    if len(buffer) != n:
        raise ConfigError(f"resume: the replay buffer {path.name} loaded {len(buffer)} items, {CHECKPOINT} "
                          f"expects {n}")


def _leaves(d: dict):
    for v in d.values():
        if isinstance(v, dict):
            yield from _leaves(v)
        else:
            yield v


def save_checkpoint(run_dir: Path, learner, counters: dict, replay: bool, identity: dict | None = None) -> None:
    """``identity``: ``model_identity(cfg)``, what a later read checks the run's config against."""
    run_dir = Path(run_dir)
    frames = int(counters["frames"])
    buffer = getattr(learner, "buffer", None) if replay else None
    meta = save_replay(run_dir, buffer, frames) if buffer is not None else None
    state = {"format": FORMAT, "learner": learner.state_dict(), "counters": dict(counters), "rng": rng_state(),
             "replay": meta}
    if identity is not None:
        state["model"] = dict(identity)
    _save(state, run_dir / CHECKPOINT, "checkpoint", frames)
    for old in run_dir.glob(f"{REPLAY_PREFIX}*.pt"):  # files no checkpoint names any more
        if meta is None or old.name != meta["file"]:
            old.unlink(missing_ok=True)


def load_checkpoint(run_dir: Path, learner, replay: bool, cfg=None) -> dict:
    """Restore ``learner``, the RNGs and (``replay``) the replay buffer; returns the counters. ``cfg``: the
    run's config, which the checkpoint's recorded model must match (``check_identity``)."""
    path = Path(run_dir) / CHECKPOINT
    if not path.exists():
        raise ConfigError(f"resume: no {CHECKPOINT} in {run_dir} (a run stopped before its first checkpoint "
                          "cannot be resumed: start it anew in a new directory)")
    state = safe_load(path)
    try:
        if cfg is not None:
            check_identity(state, cfg, path)
        check_finite_weights(state, path)
        check_fits(learner.state_dict().get("loss", {}), state["learner"].get("loss", {}), path)
    except ConfigError as err:
        raise ConfigError(f"resume: {err}") from None
    try:
        learner.load_state_dict(state["learner"])
    except (RuntimeError, KeyError, ValueError) as err:
        raise ConfigError(f"resume: {path} does not fit the run's config ({load_error_line(err)})") from None
    set_rng_state(state["rng"])
    buffer = getattr(learner, "buffer", None)
    if replay and buffer is not None:
        if state.get("replay") is None:
            raise ConfigError(f"resume: {path} holds no replay buffer (checkpoint.replay_buffer was off when it "
                              "was written)")
        load_replay(run_dir, buffer, state["replay"], getattr(learner, "replay_keys", None),
                    getattr(learner, "state_keys", ()))
    return dict(state["counters"])
