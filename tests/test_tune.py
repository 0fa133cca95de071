"""The tuning protocol (study/tuning/protocol.yaml, study/tune.py): equal budgets, balanced
designs, every planned run a valid training config, winners that become configs."""

import sys
from pathlib import Path

import pytest
import yaml
from omegaconf import OmegaConf

from osfd_torchrl.training.config import compose_config
from osfd_torchrl.training.validate import validate_config

ROOT = Path(__file__).parents[1]
sys.path.insert(0, str(ROOT / "study"))
import tune  # noqa: E402


def study_cfg(*overrides: str):
    """A training config with the study's sweep configs on the search path (as its runs are started)."""
    return compose_config(*overrides, search_path=[ROOT / "study" / "conf"])


@pytest.fixture(scope="module")
def protocol():
    return tune.load_protocol()


def test_every_method_of_a_budget_gets_as_many_trials_and_runs(protocol):
    runs = tune.plan(protocol)
    by_budget: dict[str, set[int]] = {}
    for m, spec in protocol["methods"].items():
        mine = [r for r in runs if r.method == m]
        by_budget.setdefault(spec["cells"], set()).add(len(mine))
        assert {r.seed for r in mine} == set(protocol["seeds"])
    assert by_budget == {"dqn": {8 * 3 * 2}, "ppo": {4 * 2 * 2}}
    assert not {100, 101} & set(range(10)) and set(protocol["seeds"]) == {100, 101}  # never a study seed


@pytest.mark.parametrize("method", ["ann", "drqn", "snn", "osfd", "ppo_ann", "ppo_osfd"])
def test_each_design_tries_both_levels_of_every_factor_equally_and_starts_at_the_defaults(protocol, method):
    trials = tune.design(protocol, method)
    assert all(level == 0 for level in trials[0].values())  # trial 0: every factor at "-"
    for factor in trials[0]:
        assert sum(t[factor] for t in trials) == len(trials) // 2, factor
    assert len({tuple(sorted(t.items())) for t in trials}) == len(trials)  # no trial twice


def test_the_osfd_search_space_holds_the_leak_readings(protocol):
    settings = {s for t in tune.design(protocol, "osfd") for s in tune.trial_settings(protocol, "osfd", t)}
    assert {"model.psi=synaptic", "model.psi=input", "model.cos_center=0.9", "model.init=firing",
            "model.tau_max=0.5", "algo.target_update=soft"} <= settings


@pytest.mark.parametrize("method", ["ann", "drqn", "snn", "osfd", "ppo_ann", "ppo_osfd"])
def test_every_trial_composes_to_a_valid_training_config(protocol, method):
    runs = [r for r in tune.plan(protocol) if r.method == method and r.seed == 100]
    for r in runs[:: len(protocol["cells"][protocol["methods"][method]["cells"]])]:  # one cell per trial
        cfg = study_cfg(f"+reproduce={r.sweep}", *r.overrides)
        validate_config(cfg)
        assert cfg.seed == 100 and cfg.eval.interval > 0
        assert cfg.algo.name == ("ppo" if method.startswith("ppo") else "dqn")
        assert r.command.startswith("python -m osfd_torchrl.train hydra.searchpath=[file://study/conf] +reproduce=")


def _plant(run_dir: Path, values: list[float], final: float) -> None:
    import json

    run_dir.mkdir(parents=True)
    rows = ["frames,mean"] + [f"{5000 * i},{v}" for i, v in enumerate(values)]
    (run_dir / "eval_curve.csv").write_text("\n".join(rows) + "\n")
    (run_dir / "eval.json").write_text(json.dumps({"mean": final}))


def test_the_winner_is_the_best_mean_normalised_auc_and_becomes_a_config(protocol, tmp_path):
    runs = [r for r in tune.plan(protocol) if r.method == "osfd"]
    for r in runs:
        good = r.trial == 5
        value = 0.9 if good else 0.1
        if r.cell == "env=mediumClassic":
            value = -50.0 if good else -400.0
        _plant(tmp_path / "runs" / r.sweep / r.name, [value] * 3, value)
    text, winners = tune.summarize(protocol, tmp_path / "runs")
    assert winners == {"osfd": 5}  # the other methods have no runs: no winner yet
    assert "| **5** |" in text and "## ann" in text
    extra = tmp_path / "conf"  # a config directory of one's own, searched beside the package's (whose
    (extra / "tuned").mkdir(parents=True)  # tuned/osfd.yaml is the real winner: a name of its own here)
    (extra / "tuned" / "planted_osfd.yaml").write_text(tune.tuned_config(protocol, "osfd", 5))
    cfg = compose_config("+tuned=planted_osfd", search_path=[extra])
    expected = dict(s.split("=", 1) for s in tune.trial_settings(protocol, "osfd", tune.design(protocol, "osfd")[5])
                    if "." in s.split("=", 1)[0])
    assert cfg.model.family == "osfd"
    for key, value in expected.items():
        assert str(OmegaConf.select(cfg, key)) == str(yaml.safe_load(value)), key


def test_a_protocol_with_unequal_budgets_is_refused(tmp_path):
    data = yaml.safe_load(tune.PROTOCOL.read_text())
    data["methods"]["osfd"]["factors"].append("init")
    del data["methods"]["osfd"]["generated"]["init"]
    bad = tmp_path / "protocol.yaml"
    bad.write_text(yaml.safe_dump(data))
    with pytest.raises(SystemExit, match="unequal trial counts"):
        tune.load_protocol(bad)


def test_main_effects_name_the_factor_that_moves_the_objective(protocol, tmp_path):
    runs = [r for r in tune.plan(protocol) if r.method == "osfd"]
    levels = tune.design(protocol, "osfd")
    lo, hi = protocol["bounds"]["env=s_shape"]
    for r in runs:
        if r.cell != "env=s_shape":
            lo_c, hi_c = protocol["bounds"][r.cell]
        else:
            lo_c, hi_c = lo, hi
        frac = (0.8 if levels[r.trial]["init"] else 0.4) + 0.01 * (r.seed - 100)  # init alone moves it
        value = lo_c + frac * (hi_c - lo_c)
        _plant(tmp_path / "runs" / r.sweep / r.name, [value] * 3, value)
    text, winners = tune.summarize(protocol, tmp_path / "runs")
    line = next(s for s in text.splitlines() if s.startswith("Main effects"))
    assert "init +0.400 [" in line and "lr +0.000 [" in line and "psi +0.000 [" in line
    assert "init = lr x target" in line and "screening" in line
    assert line.endswith("Above 0 under Holm's correction over the 7 factors: init.")  # where a default may move
    assert levels[winners["osfd"]]["init"] == 1
    assert text.count("Main effects") == 1  # only a method whose trials are all done
    winner = next(s for s in text.split("## Winners")[1].splitlines() if s.startswith("| osfd |"))
    assert f"| osfd | {winners['osfd']} | " in winner and "`model.init=firing`" in winner
    assert "+0.805 / +0.405" in winner  # the winner's objective beside the defaults' (seeds 100, 101: +0.005)
