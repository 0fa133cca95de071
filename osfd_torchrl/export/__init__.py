"""Leaving TorchRL: a trained spiking policy as a NIR graph (docs/design.md §7).

``to_nir(policy_or_run_dir)`` returns a ``nir.NIRGraph``: ``Input -> [Flatten] -> syn0 (Affine | Conv2d)
-> lif0 (CubaLIF) -> ... -> readout (Affine) -> Output``, with the neuron mapped exactly for one Euler step
(``mapping.py``) and the decision protocol in the graph's metadata. ``python -m osfd_torchrl.export RUN_DIR``
writes it to a file. Which families export:

- ``osfd_fixed``, ``qann``: exactly. ``snn``: exactly, as the per-step graph with ``time_steps`` and
  ``reset_every_decision`` in the metadata (a reader runs ``time_steps`` steps per decision and averages).
- ``osfd``: the adaptive leak has no NIR primitive; refused, or with ``freeze_tau=True`` exported with each
  layer's mean tau over evaluation episodes, its action agreement with the adaptive policy in the metadata.
- ``ann`` (ReLU) and ``drqn`` (LSTM): refused, NIR 1.0.8 has neither node.

``nir`` and the reader libraries are optional (``pip install -e '.[nir]'``) and imported only here.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path

from tensordict.nn import TensorDictSequential
from torch import nn
from torchrl.data import OneHot

from ..algorithms.exploration import FirstMaxQValueModule
from ..errors import ConfigError
from ..modules import LIFCore
from ..training.load import load_env, load_policy
from .freeze import agreement, record_episodes
from .freeze import freeze_tau as _freeze
from .mapping import DEFAULT_DT, NEURON_NODES, core_family, core_to_nir, graph_differences, import_nir, neuron_constants

__all__ = ["DEFAULT_DT", "NEURON_NODES", "core_family", "core_to_nir", "find_core", "graph_differences",
           "neuron_constants", "read_nir", "to_nir", "write_nir"]


def find_core(policy: nn.Module):
    """The one ``LIFCore`` inside ``policy``; a one-line ``ConfigError`` for what cannot be exported."""
    if isinstance(policy, LIFCore):
        return policy
    if not isinstance(policy, nn.Module):
        raise ConfigError(f"to_nir takes a policy module or a run directory, got {type(policy).__name__}")
    cores = [m for m in policy.modules() if isinstance(m, LIFCore)]
    if len(cores) == 1:
        return cores[0]
    if len(cores) > 1:
        raise ConfigError(f"the module holds {len(cores)} spiking cores (an actor and a critic?): pass the one to "
                          f"export")
    kinds = {type(m) for m in policy.modules()}
    if any("LSTM" in k.__name__ for k in kinds):  # torchrl's LSTMModule, our LeanLSTMModule, nn.LSTM
        raise ConfigError("model family 'drqn' is not exported: NIR 1.0.8 has no LSTM node (export osfd_fixed, "
                          "qann, snn or osfd)")
    if nn.ReLU in kinds:
        raise ConfigError("model family 'ann' is not exported: it is a ReLU network and NIR 1.0.8 has no ReLU node "
                          "(its neurons spike); export qann, osfd_fixed, snn or osfd")
    raise ConfigError(f"no spiking core (LIFCore) in the {type(policy).__name__}: nothing to export")


def _acting_policy(policy: nn.Module, core, env) -> nn.Module:
    """A module that writes ``action`` (greedy over the core's output) for ``env.rollout``."""
    out_keys = getattr(policy, "out_keys", [])
    if "action" in out_keys:
        return policy

    spec = env.action_spec
    if not isinstance(spec, OneHot):
        raise ConfigError(f"the frozen-tau agreement is measured on discrete (one-hot) actions; the env has "
                          f"{type(spec).__name__} actions")
    return TensorDictSequential(policy, FirstMaxQValueModule(spec=spec, action_value_key=core.out_key))


def to_nir(policy_or_run_dir, *, freeze_tau: bool | Sequence[float] = False, dt: float = DEFAULT_DT,
           neuron: str = "cubalif", env=None, episodes: int = 20, max_steps: int | None = None):
    """The policy's spiking core as a ``nir.NIRGraph`` (docs/design.md §7).

    Args:
        policy_or_run_dir: a ``LIFCore``, a module holding one (e.g. the DQN policy or a PPO actor), or a run
            directory of ``python -m osfd_torchrl.train`` (loaded with ``training.load.load_policy``).
        freeze_tau: adaptive ``osfd`` only (otherwise an error): ``True`` measures each layer's mean tau over
            ``episodes`` greedy episodes in ``env`` (a run directory's own env by default) and records the
            frozen graph's action agreement with the adaptive policy in ``metadata["freeze_tau"]``; a sequence
            gives the taus themselves (no agreement measured unless ``env`` is given).
        dt: the Euler step the graph is written for (1e-4: snnTorch's fixed step; only ``dt / tau_mem`` matters).
        neuron: ``"cubalif"`` (default; CubaLIF with an instantaneous synapse) or ``"lif"`` (NIR's plain LIF).
        env / episodes / max_steps: where and how long the frozen tau is measured.

    Raises:
        ConfigError: a family or layer NIR cannot say (``ann``, ``drqn``, ``osfd`` without ``freeze_tau``,
            ``tau = 1``), or options that do not fit.
    """
    import_nir()
    if isinstance(policy_or_run_dir, (str, os.PathLike)):
        run_dir = Path(policy_or_run_dir)
        if not run_dir.is_dir():
            raise ConfigError(f"{run_dir}: not a run directory")
        policy = load_policy(run_dir)
        if freeze_tau is True and env is None:
            env = load_env(run_dir)
    else:
        policy = policy_or_run_dir
    core = find_core(policy)
    family = core_family(core)

    def build(taus=None, extra=None):
        return core_to_nir(core, taus=taus, dt=dt, neuron=neuron, metadata=extra)

    if not core.adaptive:
        if freeze_tau is not False:
            raise ConfigError(f"freeze_tau is for the adaptive leak (family 'osfd'); family {family!r} has a fixed "
                              f"leak and exports exactly without it")
        return build()
    if freeze_tau is False:
        raise ConfigError("model family 'osfd' is not exported exactly: its adaptive leak (paper eq. 15) has no NIR "
                          "primitive; pass freeze_tau=True (--freeze-tau) to export it with each layer's mean tau "
                          "over evaluation episodes (an approximation, its action agreement reported)")
    if freeze_tau is True:
        if env is None:
            raise ConfigError("freeze_tau=True measures tau in an env: pass env=... (or a run directory)")
        acting = _acting_policy(policy, core, env)
        _, report, _ = _freeze(core, env, acting, episodes=episodes, max_steps=max_steps, build=build)
    else:
        taus = [float(t) for t in freeze_tau]
        report = {"tau": taus}
        if env is not None:
            runs = record_episodes(env, _acting_policy(policy, core, env), core, episodes, max_steps)
            report.update(agreement(build(taus), runs, core.out_key))
    report["tau"] = [float(t) for t in report["tau"]]
    return build(report["tau"], {"exact": False, "freeze_tau": report})


def write_nir(graph, path) -> Path:
    """``nir.write`` the graph to ``path`` and read it back; a ``ConfigError`` if what reads back differs."""
    nir = import_nir()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    nir.write(str(path), graph)
    diffs = graph_differences(graph, nir.read(str(path)))
    if diffs:
        raise ConfigError(f"{path}: nir.read gives a different graph ({'; '.join(diffs[:3])})")
    return path


def read_nir(path):
    """``nir.read`` (a one-line ``ConfigError`` for a missing file)."""
    nir = import_nir()
    if not Path(path).is_file():
        raise ConfigError(f"{path}: no such NIR file")
    return nir.read(str(path))
