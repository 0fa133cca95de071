"""Our policy against an imported graph on the same observations, step by step (docs/design.md §7).

``record_observations`` records a greedy run of a policy in an env (episodes restart inside the record,
flagged by ``is_init``); ``policy_trace`` steps our ``LIFCore`` through it exactly as a collector would (the
state carried in TensorDicts, zeroed at ``is_init``); ``reader_trace`` steps a reader's adapter through it
(reset at every ``is_init``); ``compare_traces`` says where they differ.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import torch
from tensordict import TensorDict
from torchrl.envs import ExplorationType, set_exploration_type
from torchrl.modules.utils import get_primers_from_module

from ..errors import ConfigError
from ..modules import IS_INIT
from ..spiking.lif import lif_step


@dataclass
class Trace:
    """One run over a recorded sequence: outputs ``[T, A]``, greedy actions ``[T]``, membranes per LIF layer
    ``[T, *shape]`` (after the reset, at the end of each decision) and the smallest ``|u - theta|`` seen."""

    outputs: torch.Tensor
    actions: torch.Tensor
    membranes: list[torch.Tensor] = field(default_factory=list)
    margin: float = float("inf")


def ensure_primer(env, policy) -> None:
    """Append the policy's state primer to ``env`` unless the env already writes those keys."""
    primer = get_primers_from_module(policy, warn=False)
    if primer is None:
        return
    spec = env.observation_spec
    have = set(spec.keys(True, True))
    want = set(primer.primers.keys(True, True))
    if not want & have:
        env.append_transform(primer)
        return
    for k in want:
        mine = tuple(primer.primers[k].shape)
        if k not in have or tuple(spec[k].shape)[-len(mine):] != mine:
            raise ConfigError(f"the env already carries the state of another model ({k!r}): use a fresh env")


@torch.no_grad()
def record_observations(env, policy, steps: int) -> tuple[torch.Tensor, torch.Tensor]:
    """``steps`` greedy steps of ``policy`` in ``env`` (TorchRL's deterministic exploration), the env restarting
    whenever an episode ends: ``(observations [T, *obs], is_init [T])`` of the first env of a batch."""
    ensure_primer(env, policy)
    with set_exploration_type(ExplorationType.DETERMINISTIC):
        data = env.rollout(int(steps), policy, break_when_any_done=False)
    data = data.reshape(-1, data.shape[-1])[0] if data.batch_dims > 1 else data
    obs = data["observation"]
    if IS_INIT in data.keys():
        init = data[IS_INIT].reshape(obs.shape[0]).clone().bool()
    else:
        init = torch.zeros(obs.shape[0], dtype=torch.bool)
    init[0] = True
    return obs.clone(), init


@torch.no_grad()
def policy_trace(core, observations: torch.Tensor, is_init: torch.Tensor) -> Trace:
    """Our core, one decision per step on a batch of one, in step mode (what a collector runs)."""
    T = observations.shape[0]
    outs, mems = [], [[] for _ in core.synapses]
    if core.state_keys:
        state = {k: torch.zeros(1, *core._state_shapes[k]) for k in core.state_keys}
        for t in range(T):
            td = TensorDict({"observation": observations[t:t + 1], IS_INIT: is_init[t].reshape(1, 1), **state}, [1])
            td = core(td)
            outs.append(td[core.out_key][0])
            state = {k: td["next", k] for k in core.state_keys}
            for i, v in enumerate(core.layer_views(state[core.membrane_key][0], "v")):
                mems[i].append(v)
    else:  # stateless (qann, snn): the membranes from the currents the synapses produce, through lif_step
        currents: list[list[torch.Tensor]] = [[] for _ in core.synapses]
        hooks = [syn.register_forward_hook(lambda m, a, out, i=i: currents[i].append(out.detach()))
                 for i, syn in enumerate(core.synapses)]
        try:
            for t in range(T):
                for c in currents:
                    c.clear()
                td = TensorDict({"observation": observations[t:t + 1]}, [1])
                outs.append(core(td)[core.out_key][0])
                for i in range(len(core.synapses)):
                    v = None
                    for step in range(core.time_steps):
                        c = currents[i][0 if i == 0 else step]  # the first layer's current is computed once
                        _, v = lif_step(c, v, core.tau, core.threshold)
                    mems[i].append(v[0])
        finally:
            for h in hooks:
                h.remove()
    outputs = torch.stack(outs)
    return Trace(outputs, outputs.argmax(-1), [torch.stack(m) for m in mems])


@torch.no_grad()
def reader_trace(reader, observations: torch.Tensor, is_init: torch.Tensor) -> Trace:
    """A reader adapter (``readers.load_reader``) on the same sequence, reset at every episode start."""
    outs, mems, margin = [], [[] for _ in reader.neurons], float("inf")
    for t in range(observations.shape[0]):
        if bool(is_init[t]):
            reader.reset()
        outs.append(reader.decide(observations[t:t + 1].float())[0].detach().clone())
        for i, n in enumerate(reader.neurons):
            mems[i].append(reader.membranes[n][0].detach().clone())
        runner = getattr(reader, "runner", None)
        if runner is not None and runner.margins:
            margin = min(margin, min(float(m) for m in runner.margins.values()))
    outputs = torch.stack(outs)
    return Trace(outputs, outputs.argmax(-1), [torch.stack(m) for m in mems], margin)


def compare_traces(ours: Trace, theirs: Trace) -> dict:
    """Action agreement, the largest output and membrane differences, and the first step that disagrees."""
    if ours.outputs.shape != theirs.outputs.shape:
        raise ConfigError(f"outputs {tuple(theirs.outputs.shape)} != ours {tuple(ours.outputs.shape)}")
    same = ours.actions == theirs.actions
    bad = (~same).nonzero()
    out = {
        "steps": int(same.numel()),
        "action_agreement": float(same.float().mean()),
        "first_action_mismatch": int(bad[0]) if bad.numel() else None,
        "max_abs_output": float((ours.outputs - theirs.outputs).abs().max()),
        "max_abs_membrane": [float((a - b.reshape(a.shape)).abs().max()) for a, b in zip(ours.membranes,
                                                                                        theirs.membranes)],
    }
    if len(ours.membranes) != len(theirs.membranes):
        raise ConfigError(f"{len(theirs.membranes)} neuron layers != ours {len(ours.membranes)}")
    return out


def verify(graph, core, observations: torch.Tensor, is_init: torch.Tensor, readers=("snntorch", "norse"),
           reference: Trace | None = None) -> dict[str, dict]:
    """Each reader's trace on the sequence against ours (``reference``, default ``policy_trace(core, ...)``)."""
    from .readers import load_reader

    ours = reference if reference is not None else policy_trace(core, observations, is_init)
    results = {}
    for name in readers:
        reader = load_reader(name, graph)
        result = compare_traces(ours, reader_trace(reader, observations, is_init))
        result["version"] = reader.version
        results[name] = result
    return results
