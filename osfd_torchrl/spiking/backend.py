"""Which implementation runs a ``LIFCore`` step, in one place: the fused C++ kernel's build and load,
the process-wide switches, and the per-call checks (docs/design.md §6).

Backends (``LIFCore(backend=...)``):

- ``"reference"``: the composition of ``lif.py`` in PyTorch: any dtype and device, ``torch.vmap``,
  ``torch.compile``, any surrogate. The definition the others are tested against.
- ``"fused"``: the C++ kernel (``csrc/``): float32 CPU tensors outside vmap/compile, ATan or sigmoid
  surrogate. A linear core runs its whole acting step as one call and its ``time_steps=1`` training
  step as one autograd node; other cores run the fused layer step per layer. Refused at construction
  where the kernel cannot load or the surrogate has no kernel, and per call on tensors it cannot take.
- ``"auto"`` (default): ``"fused"`` wherever it can run, else ``"reference"``.

Synapse backends (``LIFCore(synapse_backend=...)``), for the spiking inputs of a fused linear core's
acting step: ``"dense"`` (``at::linear``, what ``nn.Linear`` runs), ``"event"`` (sum the weight columns
of active inputs) or ``"auto"`` (a cost model picks per call; see ``synapse_costs``).

Process-wide switches, read by ``"auto"`` only: ``OSFD_FUSED=0`` or ``set_fused(False)`` makes the
kernel unavailable (``"fused"`` is then refused); ``OSFD_EVENT=0`` or ``set_event_synapses(False)``
makes ``"auto"`` synapses dense.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import sys
import threading
import warnings
from pathlib import Path

import torch

from .surrogate import ATan, Sigmoid, SpikeFn

BACKENDS = ("auto", "reference", "fused")
SYNAPSE_BACKENDS = ("auto", "dense", "event")
SYNAPSE_MODE = {"auto": 0, "event": 1, "dense": 2}  # the kernel's synapse_forward modes
_SURROGATE_KIND = {ATan: 0, Sigmoid: 1}

_SOURCES = ("layer_step.cpp", "synapse.cpp", "stack.cpp", "bindings.cpp")
_HEADERS = ("common.h",)
_CSRC = Path(__file__).resolve().with_name("csrc")  # resolved: the build name and ninja see one path
# -fno-trapping-math lets GCC vectorize the branch-free spike loop
_CFLAGS = ("-O3", "-fno-trapping-math")
_BUILD_WAIT_S = 900.0  # a first build takes ~30-60 s on 2 cores; a lock held longer than this is given up on

_EXT = None
_EXT_ERROR: str | None = None
_LOAD_LOCK = threading.Lock()
_FUSED = os.environ.get("OSFD_FUSED", "1") != "0"
_EVENT = os.environ.get("OSFD_EVENT", "1") != "0"
# functorch's wrapper test has no public API (vmap'd tensors look like plain ones); without it,
# nothing is fused (checked by tests/test_fused_kernel.py::test_vmap_and_custom_surrogates_use_the_reference)
_is_wrapped = getattr(torch._C._functorch, "is_functorch_wrapped_tensor", None)


def set_fused(enabled: bool) -> bool:
    """Make the fused kernel available (True) or not (False) to this process; returns the previous setting."""
    global _FUSED
    previous, _FUSED = _FUSED, bool(enabled)
    return previous


def set_event_synapses(enabled: bool) -> bool:
    """Let ``synapse_backend="auto"`` run event-driven where the cost model says it is cheaper (True)
    or always dense (False, bit for bit what the layer-by-layer path gives); returns the previous setting."""
    global _EVENT
    previous, _EVENT = _EVENT, bool(enabled)
    return previous


def event_synapses_enabled() -> bool:
    return _EVENT


def build_name() -> str:
    """The extension's cache name: a hash of its sources, where they lie, the torch version, Python and
    the flags, so that two checkouts or environments on one machine never rebuild each other's build
    (ninja's build file names the sources by absolute path: two checkouts of one commit sharing a
    directory would each see the other's build as stale and rebuild it, every process start)."""
    h = hashlib.sha256(str(_CSRC).encode())
    for name in (*_SOURCES, *_HEADERS):
        h.update(name.encode())
        h.update((_CSRC / name).read_bytes())
    h.update(f"{torch.__version__}|{sys.version_info[:2]}|{' '.join(_CFLAGS)}".encode())
    return f"osfd_lif_kernel_{h.hexdigest()[:12]}"


def build_directory() -> Path:
    """Where the extension is built and cached (under torch's extension root, ``TORCH_EXTENSIONS_DIR``)."""
    from torch.utils.cpp_extension import get_default_build_root

    return Path(os.environ.get("TORCH_EXTENSIONS_DIR") or get_default_build_root()) / build_name()


def _ensure_ninja_on_path() -> None:
    """torch's loader runs ``ninja`` from PATH; the ``ninja`` package installs it beside the interpreter,
    which is not on PATH when the venv is not activated."""
    if shutil.which("ninja"):
        return
    try:
        import ninja
    except ImportError:
        return  # torch then says "Ninja is required"; we warn and fall back
    os.environ["PATH"] = ninja.BIN_DIR + os.pathsep + os.environ.get("PATH", "")


def _build_and_load():
    """Build (once per machine and source hash) and load the extension, under an OS-level lock."""
    from filelock import FileLock, Timeout
    from torch.utils.cpp_extension import load

    _ensure_ninja_on_path()
    build_dir = build_directory()
    build_dir.mkdir(parents=True, exist_ok=True)
    lock = FileLock(str(build_dir) + ".osfd.lock")  # released by the OS if this process dies
    try:
        lock.acquire(timeout=1.0)
    except Timeout:
        print(f"osfd_torchrl: waiting for another process building the LIF kernel in {build_dir}",
              file=sys.stderr, flush=True)
        lock.acquire(timeout=_BUILD_WAIT_S)
    try:
        baton = build_dir / "lock"
        if baton.exists():  # we hold the only lock: torch's baton was left by a builder that died
            baton.unlink()
            warnings.warn(f"osfd_torchrl: removed a stale build lock left by an interrupted build ({baton})",
                          stacklevel=4)
        return load(build_name(), [str(_CSRC / s) for s in _SOURCES], extra_cflags=list(_CFLAGS),
                    extra_include_paths=[str(_CSRC)], build_directory=str(build_dir))
    finally:
        lock.release()


def kernel():
    """The loaded extension, or None where it is unavailable (switched off, no compiler or ninja...)."""
    global _EXT, _EXT_ERROR
    if not _FUSED or _EXT is not None or _EXT_ERROR is not None:
        return _EXT if _FUSED else None
    with _LOAD_LOCK:
        if _EXT is None and _EXT_ERROR is None:
            try:
                _EXT = _build_and_load()
            except Exception as err:  # no compiler, no ninja, read-only cache...: stay correct, be slower
                _EXT_ERROR = f"{type(err).__name__}: {err}".strip().splitlines()[0]
                warnings.warn(f"osfd_torchrl: fused LIF kernel unavailable ({_EXT_ERROR}); using the reference "
                              "implementation", stacklevel=3)
    return _EXT


def unavailable_reason() -> str | None:
    """Why the fused kernel cannot run in this process, or None where it can (builds it on first call)."""
    if not _FUSED:
        return "switched off (OSFD_FUSED=0 or set_fused(False))"
    if kernel() is None:
        return f"it did not build or load ({_EXT_ERROR})"
    return None


def surrogate_kind(surrogate: SpikeFn) -> int | None:
    """Kernel code of a surrogate (0 ATan, 1 sigmoid), or None when the kernel cannot run it."""
    return _SURROGATE_KIND.get(type(surrogate))


def can_fuse(x: torch.Tensor) -> bool:
    """Whether tensors like ``x`` can go through the fused kernel (checked once per forward)."""
    if not _FUSED or not x.is_cpu or x.dtype is not torch.float32:
        return False
    if _is_wrapped is None or _is_wrapped(x) or torch.compiler.is_compiling():
        return False
    return kernel() is not None


def why_not_fused(x: torch.Tensor) -> str:
    """What keeps tensors like ``x`` off the kernel (for the error of an explicit ``backend="fused"``)."""
    if not x.is_cpu or x.dtype is not torch.float32:
        return f"the kernel takes float32 CPU tensors, got {x.dtype} on {x.device}"
    if _is_wrapped is None or _is_wrapped(x) or torch.compiler.is_compiling():
        return "the kernel does not run under torch.vmap or torch.compile"
    return unavailable_reason() or "unknown"


def check_backend(backend: str, synapse_backend: str, surrogate: SpikeFn) -> None:
    """Validate a core's backend choice at construction (``ValueError`` naming what is wrong)."""
    if backend not in BACKENDS:
        raise ValueError(f"backend must be one of {BACKENDS}, got {backend!r}")
    if synapse_backend not in SYNAPSE_BACKENDS:
        raise ValueError(f"synapse_backend must be one of {SYNAPSE_BACKENDS}, got {synapse_backend!r}")
    if backend == "reference" and synapse_backend != "auto":
        raise ValueError(f"synapse_backend={synapse_backend!r} selects a fused-kernel path; backend='reference' "
                         "runs every synapse as its own module (use synapse_backend='auto')")
    if backend == "fused":
        if surrogate_kind(surrogate) is None:
            raise ValueError(f"backend='fused' runs the ATan and sigmoid surrogates, got {surrogate!r} "
                             "(use backend='auto' or 'reference')")
        reason = unavailable_reason()
        if reason is not None:
            raise ValueError(f"backend='fused' needs the C++ kernel, which is unavailable here: {reason}")


def synapse_costs() -> dict[str, float]:
    """The cost model that ``synapse_backend="auto"`` decides by (ns terms; see ``csrc/synapse.cpp``)."""
    ext = kernel()
    if ext is None:
        raise RuntimeError(f"the fused kernel is unavailable: {unavailable_reason()}")
    return dict(ext.synapse_costs())


def set_synapse_costs(**costs: float) -> dict[str, float]:
    """Replace cost-model constants by name (e.g. the fit ``benchmarks/bench_synapse.py`` prints);
    returns the previous model. Unknown names raise and change nothing."""
    previous = synapse_costs()
    unknown = set(costs) - set(previous)
    if unknown:
        raise ValueError(f"unknown synapse cost(s) {sorted(unknown)}; known: {sorted(previous)}")
    kernel().set_synapse_costs({k: float(v) for k, v in costs.items()})
    return previous


def synapse_plan(batch: int, in_features: int, out_features: int, active: int, binary: bool = True,
                 threads: int | None = None) -> tuple[float, float, bool]:
    """The cost model's verdict for one synapse call: ``(dense ns, event-driven ns, runs event-driven)``."""
    threads = torch.get_num_threads() if threads is None else threads
    return tuple(kernel().synapse_plan(batch, in_features, out_features, active, binary, threads))
