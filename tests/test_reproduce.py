"""The reproduction study's sweep configs: every sweep composes, and the driver counts its runs right."""

import sys
from pathlib import Path

import pytest
from test_train import cfg_of

sys.path.insert(0, str(Path(__file__).parents[1] / "benchmarks"))
import reproduce  # noqa: E402


@pytest.mark.parametrize("name", reproduce.SWEEPS)
def test_every_sweep_composes_with_its_first_cell(name):
    params = reproduce.sweep_params(name)
    first = [f"{k}={v.split(',')[0]}" for k, v in params.items() if k != "seed"]
    cfg = cfg_of(f"+reproduce={name}", *first, "seed=0")
    assert cfg.eval.episodes == 20 and cfg.total_frames > 0
    assert params["seed"] == "range(5)"  # at least 5 seeds per cell
    if cfg.algo.name != "ppo":
        assert cfg.algo.eps_decay_frames < cfg.total_frames  # exploration ends inside the budget


def test_the_driver_counts_runs_of_a_sweep_product():
    assert reproduce.expected_runs({"env": "a,b,c", "model": "x,y", "seed": "range(5)"}) == 30
    assert sum(reproduce.expected_runs(reproduce.sweep_params(n)) for n in reproduce.SWEEPS) >= 300


def test_an_unknown_sweep_is_named_with_the_valid_ones():
    with pytest.raises(SystemExit, match="valid sweeps: maze_dqn"):
        reproduce.sweep_params("maze_dqm")
