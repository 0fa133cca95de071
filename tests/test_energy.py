"""Energy accounting: exact counts on known spike patterns, the paper's ratios, hand counts."""

import pytest
import torch
from tensordict import TensorDict
from torch import nn

from osfd_torchrl.energy import E_AC_PJ, E_MAC_PJ, EnergyMeter, dense_ops, spike_ops
from osfd_torchrl.models import FAMILIES, make_model
from osfd_torchrl.modules import LIFCore
from osfd_torchrl.spiking import LIFParameters

pytestmark = pytest.mark.core


def _td(model, n, shape):
    td = TensorDict({"observation": torch.rand(n, *shape), "is_init": torch.ones(n, 1, dtype=torch.bool)}, [n])
    if isinstance(model, LIFCore):
        for k in model.state_keys:
            td[k] = torch.zeros(n, *model._state_shapes[k])
    elif "lstm_h" in model.in_keys:
        width = model[1].lstm.hidden_size
        td["lstm_h"] = torch.zeros(n, 1, width)
        td["lstm_c"] = torch.zeros(n, 1, width)
    return td


def test_counts_are_exact_on_a_known_spike_pattern():
    syn0, syn1, ro = nn.Linear(3, 4, bias=False), nn.Linear(4, 5, bias=False), nn.Linear(5, 2)
    with torch.no_grad():
        syn0.weight.copy_(torch.tensor([[2.0, 0, 0], [0, 2.0, 0], [0, 0, 2.0], [0, 0, 0]]))
        syn1.weight.copy_(torch.full((5, 4), 0.6))
    core = LIFCore([syn0, syn1], ro, (3,), carry=False, params=LIFParameters(tau=0.0))
    x = torch.tensor([[1.0, 1.0, 0.0], [1.0, 0.0, 0.0]])  # layer 1 fires [1,1,0,0] and [1,0,0,0]
    with EnergyMeter(core) as meter:
        core(TensorDict({"observation": x}, [2]))
    s = meter.summary()
    # layer 2 currents: 1.2 (fires) and 0.6 (silent) -> 5 spikes then 0
    assert s["decisions"] == 2
    assert s["layers"]["synapses.0"]["macs_per_decision"] == 12  # analog input: 3 x 4
    assert s["layers"]["core0.l1"]["acs_per_decision"] == (2 + 1) * 5 / 2  # 3 spikes x fan-out 5
    assert s["layers"]["core0.readout"]["acs_per_decision"] == 5 * 2 / 2  # 5 spikes x fan-out 2
    assert s["energy_pj_per_decision"] == pytest.approx(E_MAC_PJ * 12 + E_AC_PJ * (7.5 + 5))
    assert s["neurons"]["core0.lif0"]["firing_rate"] == pytest.approx(3 / 8)
    assert s["neurons"]["core0.lif0"]["mortality"] == pytest.approx(0.5)  # neurons 2 and 3 never fired


def test_conv_spike_counts_are_border_exact():
    conv = nn.Conv2d(1, 2, 2)
    ones = torch.ones(1, 1, 3, 3)
    out = conv(ones)
    assert spike_ops(conv, ones) == dense_ops(conv, ones, out) == 2 * 2 * 2 * 4
    corner = torch.zeros(1, 1, 3, 3)
    corner[0, 0, 0, 0] = 1
    centre = torch.zeros(1, 1, 3, 3)
    centre[0, 0, 1, 1] = 1
    assert spike_ops(conv, corner) == 2 * 1 and spike_ops(conv, centre) == 2 * 4


def test_the_papers_15_percent_ratios():
    fams = {}
    for fam in ("ann", "osfd", "snn"):
        model = make_model(fam, (8,), 4, hidden_sizes=(64, 64), **({"time_steps": 4} if fam == "snn" else {}))
        with EnergyMeter(model) as meter:
            model(_td(model, 5, (8,)))
        fams[fam] = meter.summary()["energy_15pct_pj_per_decision"]
    assert fams["osfd"] / fams["ann"] == pytest.approx(0.15 * 0.9 / 4.6)
    assert fams["snn"] / fams["ann"] == pytest.approx(4 * 0.15 * 0.9 / 4.6)


def test_ann_mac_count_of_the_papers_grid_net_matches_a_hand_count():
    model = make_model("ann", (3, 3, 3), 4, backbone="grid")
    with EnergyMeter(model) as meter:
        model(_td(model, 1, (3, 3, 3)))
    # conv 3x3/32 pad 1 on 3x3: 9*9*32*3; conv 2x2/64: 4*2*2*64*32; FC 256->512; FC 512->4
    hand = 9 * 9 * 32 * 3 + 4 * 4 * 64 * 32 + 256 * 512 + 512 * 4
    assert meter.summary()["macs_per_decision"] == hand == 173_664


@pytest.mark.parametrize("family", FAMILIES)
def test_the_meter_works_for_every_family_and_changes_nothing(family):
    model = make_model(family, (8,), 3, hidden_sizes=(32, 32))
    td = _td(model, 6, (8,))
    plain = model(td.clone())["action_value"]
    with EnergyMeter(model) as meter:
        metered = model(td.clone())["action_value"]
    after = model(td.clone())["action_value"]
    torch.testing.assert_close(plain, metered)
    torch.testing.assert_close(plain, after)
    s = meter.summary()
    assert s["decisions"] == 6 and s["energy_pj_per_decision"] > 0
    if family in ("osfd", "osfd_fixed"):
        assert set(meter.membranes()) == {"core0.lif0", "core0.lif1"}
    if family == "drqn":
        assert s["macs_per_decision"] == 8 * 32 + 4 * 32 * (32 + 32) + 32 * 3
