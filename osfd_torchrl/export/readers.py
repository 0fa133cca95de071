"""Import an exported graph into other SNN libraries and step it one decision at a time (docs/design.md §7).

Each reader is a small adapter with the same three calls: ``reset()`` (episode start), ``decide(x)`` (one
decision on ``[N, *input]``, the graph's protocol: ``time_steps`` steps, the outputs averaged, a fresh state
first where ``reset_every_decision``) and ``membranes`` (each neuron node's ``v`` after the last step).
What each library does with our graph as it imports it, and what the adapter changes after the import:

- **snnTorch 1.0** (``snntorch.import_nir.import_from_nir``): ``CubaLIF`` -> ``Synaptic(alpha=1 - dt/tau_syn,
  beta=1 - dt/tau_mem)`` and ``LIF`` -> ``Leaky(beta=1 - dt/tau)`` with ``dt = 1e-4`` hard-coded, so our
  constants give ``alpha = 0, beta = tau`` and unit input gain exactly when the graph's ``dt`` is 1e-4.
  It imports every neuron with ``reset_mechanism="zero"``; the adapter switches it to subtraction. Setting
  ``reset_mechanism`` alone is not enough: the step function is chosen in ``__init__``, and with
  ``reset_delay=False`` snnTorch subtracts a second reset computed from the stored ``v_{t-1}`` whenever
  ``v_{t-1} > theta``; the adapter sets ``state_function = _base_sub`` and makes that stored-membrane reset
  zero. Its threshold is strict, like ours. ``Flatten`` nodes become ``nn.Flatten(start_dim, end_dim)``
  with NIR's batch-less dims, which would flatten the batch too: the adapter shifts them by one.
- **Norse 1.1** (``norse.torch.from_nir``): ``CubaLIF`` -> an LI-box synapse, ``r``, then ``LIFBoxCell``
  with the ``reset_method`` passed to ``from_nir``: ``reset_subtract`` is our reset, ``dt`` is the graph's.
  It reads a plain ``LIF`` node without ``r`` and always with a reset to ``v_reset`` (both only logged), so
  the adapter refuses ``neuron="lif"`` graphs. Same ``Flatten`` shift.

Both need the optional packages (``pip install -e '.[nir]'`` plus Norse without its dependencies, see the
Makefile); ``available_readers()`` says which are importable.
"""

from __future__ import annotations

import contextlib
import copy
import importlib.metadata
import importlib.util
import io
import logging
import math
import warnings

import torch

from ..errors import ConfigError
from .mapping import DEFAULT_DT, chain, neuron_names
from .simulate import DecisionProtocol, GraphRunner, torch_flatten_dims

READERS = ("snntorch", "norse")
SNNTORCH_DT = 1e-4  # snntorch/import_nir.py: dt = 1e-4 for every LIF and CubaLIF node


def version(package: str) -> str | None:
    """The installed version of a distribution, or None."""
    try:
        return importlib.metadata.version(package)
    except importlib.metadata.PackageNotFoundError:
        return None


def available_readers() -> dict[str, str]:
    """``{reader: version}`` for the readers that can be imported here."""
    return {name: version(name) for name in READERS if importlib.util.find_spec(name) is not None}


class _Reader(DecisionProtocol):
    name = ""

    def __init__(self, graph) -> None:
        meta = graph.metadata
        self.dt = float(meta.get("dt", DEFAULT_DT))
        self._read_protocol(meta)
        self.neurons = neuron_names(graph)
        self.flattens = [n for n in chain(graph) if type(graph.nodes[n]).__name__ == "Flatten"]
        for n in self.neurons:
            reset = graph.nodes[n].metadata.get("reset", "value")
            if reset != "subtract":
                raise ConfigError(f"node {n!r} resets by {reset!r}: the {self.name} adapter runs graphs whose neurons "
                                  f"reset by subtraction (osfd_torchrl.export.to_nir writes them)")
        self.membranes: dict[str, torch.Tensor] = {}
        self.version = version(self.name)

    def _fix_flattens(self, net) -> None:
        for name in self.flattens:
            mod = getattr(net, name)
            mod.start_dim, mod.end_dim = torch_flatten_dims(int(mod.start_dim), int(mod.end_dim))

    @torch.no_grad()
    def decide(self, x: torch.Tensor) -> torch.Tensor:
        return super().decide(x)


class SnnTorchReader(_Reader):
    """snnTorch's import, with reset by subtraction and batch-aware flattening (module docstring)."""

    name = "snntorch"

    def __init__(self, graph) -> None:
        super().__init__(graph)
        if not math.isclose(self.dt, SNNTORCH_DT, rel_tol=1e-9):
            raise ConfigError(f"snnTorch 1.0 imports every neuron with dt = {SNNTORCH_DT:g}; this graph is written "
                              f"for dt = {self.dt:g} (export it with dt=1e-4, the default)")
        import snntorch as snn
        import snntorch.utils
        from snntorch.import_nir import import_from_nir

        with contextlib.redirect_stdout(io.StringIO()):  # it prints a line (and warnings) on stdout
            self.net = import_from_nir(copy.deepcopy(graph))
        self._utils = snntorch.utils
        for name in self.neurons:
            m = getattr(self.net, name)
            if not isinstance(m, (snn.Leaky, snn.Synaptic)):
                raise ConfigError(f"snnTorch imported node {name!r} as {type(m).__name__}, not Leaky/Synaptic")
            m.reset_mechanism = "subtract"  # the buffer only: ...
            m.state_function = m._base_sub  # ... the step function was picked in __init__
            m.mem_reset = _no_reset  # no second reset from the stored v_{t-1}
        self._fix_flattens(self.net)

    def reset(self) -> None:
        self._utils.reset(self.net)

    def step(self, x: torch.Tensor) -> torch.Tensor:
        out, _ = self.net(x)
        self.membranes = {n: getattr(self.net, n).mem for n in self.neurons}
        return out


def _no_reset(mem: torch.Tensor) -> torch.Tensor:
    return torch.zeros_like(mem)


class NorseReader(_Reader):
    """Norse's import with ``reset_method=reset_subtract`` and the graph's ``dt`` (module docstring)."""

    name = "norse"

    def __init__(self, graph) -> None:
        super().__init__(graph)
        lif = [n for n in self.neurons if type(graph.nodes[n]).__name__ != "CubaLIF"]
        if lif:
            raise ConfigError(f"Norse 1.1 reads a plain LIF node ({lif[0]!r}) without its r and always with a "
                              f"reset to v_reset: export with neuron='cubalif' (the default) for Norse")
        import norse.torch as nt
        from norse.torch.functional.reset import reset_subtract

        with warnings.catch_warnings(), _quiet_logging():
            warnings.simplefilter("ignore")  # nirtorch.load is deprecated
            self.net = nt.from_nir(graph, dt=self.dt, reset_method=reset_subtract)
        self._fix_flattens(self.net)
        self.state = None

    def reset(self) -> None:
        self.state = None

    def step(self, x: torch.Tensor) -> torch.Tensor:
        with torch.no_grad():  # Norse's initial state requires grad
            out, self.state = self.net(x, self.state)
        self.membranes = {n: self.state.state[n][0][1].v for n in self.neurons}  # ((synapse, LIF state),)
        return out


class OwnReader(_Reader):
    """``GraphRunner`` behind the same three calls (no library needed)."""

    name = "osfd_torchrl"

    def __init__(self, graph) -> None:
        super().__init__(graph)
        self.runner = GraphRunner(graph)

    def reset(self) -> None:
        self.runner.reset()

    def step(self, x: torch.Tensor) -> torch.Tensor:
        out = self.runner.step(x)
        self.membranes = dict(self.runner.membranes)
        return out


_CLASSES = {"snntorch": SnnTorchReader, "norse": NorseReader, "osfd_torchrl": OwnReader}


def load_reader(name: str, graph) -> _Reader:
    """The adapter of reader ``name`` (``snntorch``, ``norse`` or ``osfd_torchrl``) on ``graph``."""
    if name not in _CLASSES:
        raise ConfigError(f"reader {name!r}: expected one of {', '.join(_CLASSES)}")
    if name != "osfd_torchrl" and importlib.util.find_spec(name) is None:
        raise ConfigError(f"reader {name!r} is not installed (make install, or pip install -e '.[nir]' and "
                          f"pip install --no-deps norse==1.1.0)")
    return _CLASSES[name](graph)


@contextlib.contextmanager
def _quiet_logging():
    root = logging.getLogger()
    level = root.level
    root.setLevel(logging.ERROR)
    try:
        yield
    finally:
        root.setLevel(level)
