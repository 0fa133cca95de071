"""Episode videos: a picture of every decision, an overlay (step, return so far, firing rates), GIF or MP4.

Frames per env family (``frame_source``):

- maze (``MazeEnv`` or ``BatchedMazeEnv``): the top-down picture of ``envs/maze/render.py`` (map, goal
  zone, the agent's observation window, the ball where the simulator has it), drawn with numpy;
- Pac-Man (``PacmanTorchEnv``): the board as ``envs/pacman/observe.render_rgb`` draws it, with the
  agent's observation window outlined;
- dmlab (the MiniWorld levels): the first-person image the agent sees (its newest frame);
- other gymnasium envs have none here (``VideoUnavailable`` says so).

``EpisodeRecorder`` takes one picture before every decision and one of the final state, overlays the
step, the return so far (``episode_reward``) and, for spiking models, one bar per LIF layer with the
share of its neurons that fired for that decision, and writes one file per episode: GIF through
imageio's Pillow plugin (nothing else needed), or MP4 through imageio with ``imageio-ffmpeg``
installed. Every frame of a video has the same size, a multiple of 16 in both directions.
"""

from __future__ import annotations

import importlib.util
import math
import os
from collections.abc import Callable
from pathlib import Path

import numpy as np
import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase

from ..envs.pacman.observe import board_channels, render_rgb
from ..envs.pacman.torchrl_env import PacmanTorchEnv
from ..errors import ConfigError
from ..extras import missing_modules
from ..modules.diagnostics import find_cores
from .run_dir import replace_atomically

VIDEO_FORMATS = ("gif", "mp4")
MIN_WIDTH = 256  # pictures are scaled up by a whole factor to at least this width
BACKGROUND = (24, 24, 28)
TEXT = (235, 235, 235)
BAR, BAR_BACK = (255, 150, 40), (70, 70, 78)


class VideoUnavailable(RuntimeError):
    """This env has no frames to record; the message says why (one line)."""


# ------------------------------------------------------------------ frames of each env family
def _outline(img: np.ndarray, top: int, left: int, bottom: int, right: int, colour, width: int = 2) -> None:
    """A rectangle's border, inclusive pixel bounds, clipped to the image."""
    h, w = img.shape[:2]
    top, left, bottom, right = max(top, 0), max(left, 0), min(bottom, h - 1), min(right, w - 1)
    img[top: top + width, left: right + 1] = colour
    img[bottom - width + 1: bottom + 1, left: right + 1] = colour
    img[top: bottom + 1, left: left + width] = colour
    img[top: bottom + 1, right - width + 1: right + 1] = colour


def pacman_frame(env, board: int = 0, cell: int = 16) -> np.ndarray:
    """Board ``board`` of a ``PacmanTorchEnv``, ``uint8 [H*cell, W*cell, 3]``, its observation window outlined."""
    e, b = env.engine, slice(board, board + 1)
    ch = board_channels(e.walls, e.food[b], e.capsules[b], e.pacman[b], e.ghost_cells()[b], e.gscared[b])[0]
    img = render_rgb(ch, cell)
    if env.radius is not None:
        (i, j), r = e.pacman[board], env.radius
        _outline(img, (i - r) * cell, (j - r) * cell, (i + r + 1) * cell - 1, (j + r + 1) * cell - 1, (240, 170, 0))
    return img


def first_person_frame(observation: torch.Tensor) -> np.ndarray:
    """The newest RGB frame of a dmlab observation (float ``[..., C, H, W]`` in [0, 1], frames stacked on C)."""
    obs = observation.detach().reshape(-1, *observation.shape[-3:])[0][-3:]
    return (obs.clamp(0, 1) * 255).round().to(torch.uint8).permute(1, 2, 0).cpu().numpy()


def frame_source(env) -> Callable[[TensorDictBase], np.ndarray]:
    """``frame(td) -> uint8 [H, W, 3]`` for the state ``env`` is in (``td``: its current tensordict).

    Raises ``VideoUnavailable`` for an env of no family with frames (see the module docstring).
    """
    base = getattr(env, "base_env", env)
    if not missing_modules("maze"):  # a maze env exists only where MuJoCo (the maze extra) does
        from ..envs.maze.batched import BatchedMazeEnv
        from ..envs.maze.env import MazeEnv
    else:
        BatchedMazeEnv = MazeEnv = type(None)  # noqa: N806 - matches no env
    if isinstance(base, BatchedMazeEnv):
        return lambda td: base.render(0)
    if isinstance(base, PacmanTorchEnv):
        return lambda td: pacman_frame(base, 0)
    inner = getattr(base, "_env", None)
    inner = getattr(inner, "unwrapped", inner)
    if isinstance(inner, MazeEnv):
        return lambda td: inner.top_down()
    if type(inner).__module__.startswith("osfd_torchrl.envs.dmlab"):
        return lambda td: first_person_frame(td.get("observation"))
    name = type(inner).__name__ if inner is not None else type(base).__name__
    raise VideoUnavailable(f"no frames for {name}: videos cover the maze, Pac-Man and dmlab envs")


# ------------------------------------------------------------------ firing rates of a decision
class FiringRates:
    """The share of each LIF layer's neurons that fired, per decision (forward pre-hooks on the layers fed
    by spikes, as ``modules.diagnostics.spiking_stats`` reads them). ``labels`` is empty for a model
    without a ``LIFCore``; ``pop()`` returns the rates since the last call (None where a layer ran not)."""

    def __init__(self, policy: torch.nn.Module) -> None:
        cores = find_cores(policy)
        self.labels: list[str] = []
        self._sum: list[float] = []
        self._n: list[int] = []
        self._hooks = []
        for c, core in enumerate(cores):
            for i, consumer in enumerate([*core.synapses[1:], core.readout]):
                if consumer is None:
                    continue
                k = len(self.labels)
                self.labels.append(f"lif{i}" if len(cores) == 1 else f"c{c}.lif{i}")
                self._sum.append(0.0)
                self._n.append(0)
                self._hooks.append(consumer.register_forward_pre_hook(self._hook(k)))

    def _hook(self, k: int):
        def hook(module, args):
            self._sum[k] += float(args[0].detach().float().mean())
            self._n[k] += 1

        return hook

    def pop(self) -> list[float | None]:
        out = [s / n if n else None for s, n in zip(self._sum, self._n)]
        self._sum = [0.0] * len(self._sum)
        self._n = [0] * len(self._n)
        return out

    def close(self) -> None:
        for h in self._hooks:
            h.remove()
        self._hooks.clear()


# ------------------------------------------------------------------ overlay
def _font(size: int):
    from PIL import ImageFont

    return ImageFont.load_default(size=size)


def _ceil16(n: int) -> int:
    return -(-n // 16) * 16


def compose_frame(picture: np.ndarray, *, step: int, ret: float | None, labels: list[str],
                  rates: list[float | None] | None) -> np.ndarray:
    """``picture`` scaled up by a whole factor (to at least ``MIN_WIDTH`` wide), a line ``step  return``
    under it and one bar per layer of ``labels`` (``rates``: fraction fired, None for no bar); the size
    depends on the picture's size and the number of layers only, padded to multiples of 16."""
    from PIL import Image, ImageDraw

    h, w = picture.shape[:2]
    k = max(1, math.ceil(MIN_WIDTH / w))
    pic = np.repeat(np.repeat(picture, k, axis=0), k, axis=1)
    line, bar_h = 16, 10
    panel = 4 + line + len(labels) * (bar_h + 3) + 2
    height, width = _ceil16(h * k + panel), _ceil16(w * k)
    canvas = np.empty((height, width, 3), dtype=np.uint8)
    canvas[:] = BACKGROUND
    canvas[: h * k, : w * k] = pic
    img = Image.fromarray(canvas)
    draw = ImageDraw.Draw(img)
    font = _font(11)
    y = h * k + 4
    text = f"step {step}" + ("" if ret is None else f"   return {ret:.4g}")
    draw.text((4, y), text, fill=TEXT, font=font)
    y += line
    label_w, value_w = 28, 44
    full = max(width - label_w - value_w - 8, 10)
    for n, label in enumerate(labels):
        rate = None if rates is None else rates[n]
        draw.text((4, y - 1), label, fill=TEXT, font=font)
        x0 = 4 + label_w
        draw.rectangle([x0, y, x0 + full, y + bar_h - 1], fill=BAR_BACK)
        if rate is not None:
            fill = int(round(min(max(rate, 0.0), 1.0) * full))
            if fill:
                draw.rectangle([x0, y, x0 + fill - 1, y + bar_h - 1], fill=BAR)
            draw.text((x0 + full + 4, y - 1), f"{rate:.1%}", fill=TEXT, font=font)
        y += bar_h + 3
    return np.asarray(img)


# ------------------------------------------------------------------ writing
def check_video_format(fmt: str) -> str:
    """``fmt`` if this machine can write it; ``ConfigError`` naming what is missing otherwise."""
    if fmt not in VIDEO_FORMATS:
        raise ConfigError(f"video format {fmt!r}: one of {', '.join(VIDEO_FORMATS)}")
    if fmt == "mp4" and _mp4_plugin() is None:
        raise ConfigError("video format mp4 needs imageio-ffmpeg (pip install imageio-ffmpeg); gif needs nothing more")
    return fmt


def _mp4_plugin() -> str | None:
    """imageio's plugin for MP4, where its encoder (imageio-ffmpeg, which ships ffmpeg) is installed."""
    return "FFMPEG" if importlib.util.find_spec("imageio_ffmpeg") is not None else None


def write_video(path: Path, frames: list[np.ndarray], fps: float) -> None:
    """``frames`` (equal ``uint8 [H, W, 3]``) to ``path`` (``.gif`` or ``.mp4``), replaced whole."""
    import imageio.v3 as iio  # the video extra (validate_config checks it for eval.video)

    path = Path(path)
    stack = np.stack(frames)
    fmt = path.suffix.lstrip(".").lower()
    if fmt == "gif":
        def write(f):
            iio.imwrite(f, stack, extension=".gif", plugin="pillow", duration=1000.0 / fps, loop=0)
    elif fmt == "mp4":
        check_video_format("mp4")

        def write(f):
            iio.imwrite(f, stack, extension=".mp4", plugin="FFMPEG", fps=fps, macro_block_size=16)
    else:
        raise ConfigError(f"{path}: a video is .gif or .mp4")
    replace_atomically(path, write)


# ------------------------------------------------------------------ recording episodes
class _Watched(TensorDictModuleBase):
    """``policy`` with a picture taken before each decision and the firing rates read after it."""

    def __init__(self, policy: torch.nn.Module, recorder: EpisodeRecorder) -> None:
        super().__init__()
        self.policy = policy
        object.__setattr__(self, "_recorder", recorder)
        self.in_keys, self.out_keys = list(policy.in_keys), list(policy.out_keys)

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        rec = self._recorder
        picture = rec.source(tensordict)
        ret = tensordict.get("episode_reward", None)
        out = self.policy(tensordict)
        rec._add(picture, None if ret is None else float(ret.sum()), rec.rates.pop())
        return out


class EpisodeRecorder:
    """One video per episode of ``env`` under ``policy``: ``watch(policy)`` for each rollout, then
    ``finish(data)`` with its result; ``videos`` lists what was written (file, frames, width, height;
    the file's path relative to ``base``, default ``out_dir``).

    Raises ``VideoUnavailable`` at construction for an env without frames, ``ConfigError`` for a
    format this machine cannot write. ``close()`` removes the firing-rate hooks.
    """

    def __init__(self, env, policy: torch.nn.Module, out_dir: Path, *, fmt: str = "gif", fps: float = 10.0,
                 prefix: str = "episode", base: Path | None = None) -> None:
        self.source = frame_source(env)
        self.fmt = check_video_format(fmt)
        if not (isinstance(fps, (int, float)) and fps > 0):
            raise ConfigError(f"fps={fps}: a number > 0")
        self.out_dir, self.fps, self.prefix = Path(out_dir), float(fps), prefix
        self.base = self.out_dir if base is None else Path(base)
        self.rates = FiringRates(policy)
        self.videos: list[dict] = []
        self._frames: list[np.ndarray] = []

    def watch(self, policy: torch.nn.Module) -> TensorDictModuleBase:
        self._frames = []
        self.rates.pop()
        return _Watched(policy, self)

    def _add(self, picture: np.ndarray, ret: float | None, rates: list[float | None]) -> None:
        step = len(self._frames)
        self._frames.append(compose_frame(picture, step=step, ret=ret, labels=self.rates.labels,
                                          rates=rates if self.rates.labels else None))

    def finish(self, data: TensorDictBase) -> dict:
        """The final state's picture, then the episode's file; returns its entry of ``videos``."""
        last = data[..., -1].get("next")
        ret = last.get("episode_reward", None)
        self._add(self.source(last), None if ret is None else float(ret.sum()), [None] * len(self.rates.labels))
        self.out_dir.mkdir(parents=True, exist_ok=True)
        path = self.out_dir / f"{self.prefix}_{len(self.videos):03d}.{self.fmt}"
        write_video(path, self._frames, self.fps)
        h, w = self._frames[0].shape[:2]
        entry = {"file": Path(os.path.relpath(path, self.base)).as_posix(), "frames": len(self._frames),
                 "width": int(w), "height": int(h), "fps": self.fps, "format": self.fmt}
        self.videos.append(entry)
        self._frames = []
        return entry

    def close(self) -> None:
        self.rates.close()

    def __enter__(self) -> EpisodeRecorder:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
