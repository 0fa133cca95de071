"""The third edition's plan (study/third_edition/plan.yaml), committed before its runs: every sweep it
names composes into a valid training config once the tuned configs exist, every cell has the plan's 10
seeds, and the orderings it says it judges are the paper's in the cells it runs."""

import sys
from pathlib import Path

import pytest
import yaml

from osfd_torchrl.training.config import compose_config
from osfd_torchrl.training.validate import validate_config

ROOT = Path(__file__).parents[1]
sys.path.insert(0, str(ROOT / "study"))
import paper  # noqa: E402
import reproduce  # noqa: E402
import tune  # noqa: E402

PLAN = yaml.safe_load((ROOT / "study" / "third_edition" / "plan.yaml").read_text())


@pytest.fixture(scope="module")
def tuned():
    """The package's tuned configs (osfd_torchrl/conf/tuned/, the tuning's winners): searched with the
    package's configs, so no extra directory is needed."""
    return ROOT / "osfd_torchrl" / "conf"


def test_the_committed_tuned_configs_are_the_committed_tunings_winners():
    protocol = tune.load_protocol()
    _, winners = tune.summarize(protocol, ROOT / "study" / "results" / "tuning" / "runs")
    assert set(winners) == set(protocol["methods"])  # every method's trials are all done
    for method, trial in winners.items():
        committed = (ROOT / "osfd_torchrl" / "conf" / "tuned" / f"{method}.yaml").read_text()
        assert committed == tune.tuned_config(protocol, method, trial), method


def _runs(sweep: str) -> list[tuple[str, ...]]:
    return reproduce.expand(reproduce.sweep_params(sweep))


@pytest.mark.parametrize("sweep", PLAN["sweeps"])
def test_every_planned_sweep_composes_into_a_valid_config_with_both_evaluations(sweep, tuned):
    runs = _runs(sweep)
    assert {int(o.split("=")[1]) for r in runs for o in r if o.startswith("seed=")} == set(PLAN["seeds"])
    for overrides in {tuple(o for o in r if not o.startswith("seed=")) for r in runs}:
        cfg = compose_config(f"+reproduce={sweep}", *overrides, "seed=0", search_path=[ROOT / "study" / "conf", tuned])
        validate_config(cfg)
        assert cfg.eval.episodes == PLAN["evaluation"]["episodes"]
        assert cfg.eval.epsilon_episodes == PLAN["evaluation"]["epsilon_episodes"]
        assert cfg.eval.epsilon == PLAN["evaluation"]["epsilon"]
        assert cfg.total_frames == (102400 if cfg.algo.name == "ppo" else 50000)
        if "+fixed_leak" in " ".join(overrides):  # the ablation: OSFD's tuned config with a constant leak
            assert cfg.model.family == "osfd" and cfg.model.tau_min == cfg.model.tau_max


def test_the_cut_order_names_the_last_sweeps_and_never_the_papers_tables():
    assert PLAN["cut_order"] == list(reversed(PLAN["sweeps"]))[:len(PLAN["cut_order"])]
    assert not {"ed3_maze_dqn", "ed3_pacman_dqn", "ed3_tau", "ed3_ppo"} & set(PLAN["cut_order"])


def test_the_judged_orderings_are_the_papers_in_the_planned_cells(tuned):
    envs = set()
    for sweep in ("ed3_maze_dqn", "ed3_pacman_dqn", "ed3_pacman_noise", "ed3_ppo"):
        for r in _runs(sweep):
            cfg = compose_config(f"+reproduce={sweep}", *r, search_path=[ROOT / "study" / "conf", tuned])
            radius, noise = cfg.env.get("radius"), cfg.env.get("noise")
            label = f"{cfg.env.label} r={radius}" + (f" noise={noise}" if noise else "")
            envs.add((label, cfg.algo.name == "ppo"))
    judged = [c for c in paper.paper_claims() if (c[0], c[1].startswith("ppo-")) in envs]
    assert len(judged) == PLAN["judged_orderings"] == 39


def test_the_third_edition_refuses_to_start_before_the_tuned_configs_exist(tmp_path):
    runs = reproduce.plan(["ed3_ppo"], more_seeds=None)
    with pytest.raises(SystemExit, match=r"no tuned config for ppo_ann, ppo_osfd in .*tune.py writes them"):
        reproduce.check_tuned(runs, tmp_path)
    for m in ("ppo_ann", "ppo_osfd"):
        (tmp_path / f"{m}.yaml").write_text("# @package _global_\n")
    reproduce.check_tuned(runs, tmp_path)


def test_a_run_made_by_other_training_code_is_not_done_in_an_edition_of_one_code(tmp_path, capsys):
    run = reproduce.plan(["ed3_ppo"], more_seeds=None)[0]
    d = tmp_path / run.sweep / run.name
    d.mkdir(parents=True)
    config: dict = {}
    for key, value in reproduce.sweep_settings(run.sweep).items():  # what the sweep file sets, as a run has it
        *parents, leaf = key.split(".")
        node = config
        for part in parents:
            node = node.setdefault(part, {})
        node[leaf] = value
    (d / "config.yaml").write_text(yaml.safe_dump(config))
    (d / "eval.json").write_text("{}")
    (d / "run.json").write_text(f'{{"command": "{run.command}", "training_code": "sha256:aaaaaaaaaaaaaaaa"}}')
    assert reproduce.is_done(run, tmp_path, code="sha256:aaaaaaaaaaaaaaaa")
    assert not reproduce.is_done(run, tmp_path, code="sha256:bbbbbbbbbbbbbbbb")
    assert "made by training code sha256:aaaaaaaaaaaaaaaa, this edition runs at sha256:bbbb" in capsys.readouterr().out
    assert reproduce.is_done(run, tmp_path)  # the second edition asks no code
