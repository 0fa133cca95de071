"""What a run records of the code that made it, and the evaluations a study reads beside the greedy one:
``run.json``'s training-code digest (a cell pools one code version), ``eval.json``'s epsilon-greedy
evaluation (DQN's own protocol) on the greedy evaluation's boards."""

import json
import shutil

import pytest
from test_report import make_run
from test_train import FAST, PPO_FAST, Q_FAST, cfg_of

from osfd_torchrl.report.collect import ReportError, check_alike, find_runs
from osfd_torchrl.train import train
from osfd_torchrl.training import provenance


def test_run_json_records_the_digest_of_the_training_code_that_made_it(tmp_path):
    train(cfg_of("env=cartpole", "model=ann", "total_frames=100", *FAST, *Q_FAST), tmp_path)
    info = json.loads((tmp_path / "run.json").read_text())
    assert info["training_code"] == provenance.training_code_digest()
    assert info["training_code"].startswith("sha256:") and len(info["training_code"]) == 7 + 16


def test_the_digest_follows_the_training_sources_and_nothing_else(tmp_path, monkeypatch):
    copy = tmp_path / "osfd_torchrl"
    shutil.copytree(provenance.PACKAGE, copy, ignore=shutil.ignore_patterns("__pycache__"))
    monkeypatch.setattr(provenance, "PACKAGE", copy)
    digest = provenance.training_code_digest.__wrapped__
    before = digest()
    assert before == provenance.training_code_digest()  # a copy of the same code: the same digest
    (copy / "report" / "tables.py").write_text((copy / "report" / "tables.py").read_text() + "\n# a report change\n")
    (copy / "conf" / "config.yaml").write_text((copy / "conf" / "config.yaml").read_text() + "\n# a comment\n")
    assert digest() == before  # reports and configs are not training code
    lif = copy / "spiking" / "lif.py"
    lif.write_text(lif.read_text() + "\n# one more line\n")
    assert digest() != before


def test_a_cell_whose_runs_come_from_two_training_codes_is_refused_naming_them(tmp_path):
    for seed, code in enumerate(["sha256:aaaaaaaaaaaaaaaa", "sha256:bbbbbbbbbbbbbbbb", None]):
        d = make_run(tmp_path, f"s{seed}", seed=seed, ret=0.5)
        (d / "run.json").write_text(json.dumps({"command": "python -m osfd_torchrl.train", "training_code": code}))
    with pytest.raises(ReportError, match=r"different training code \(sha256:aaaa.*sha256:bbbb"):
        find_runs(tmp_path)  # the report's tables never see such a cell
    shutil.rmtree(tmp_path / "s1")
    runs = find_runs(tmp_path)  # one digest and a run made before run.json recorded it
    check_alike(runs)
    assert sorted(str(r.training_code) for r in runs) == ["None", "sha256:aaaaaaaaaaaaaaaa"]


@pytest.mark.parametrize("algo", ["dqn", "ppo"])
def test_the_epsilon_evaluation_plays_the_greedy_evaluations_boards_and_leaves_it_unchanged(algo, tmp_path):
    fast = [*FAST, *(Q_FAST if algo == "dqn" else PPO_FAST), "eval.episodes=3", "eval.max_steps=40"]
    base = [f"algo={algo}", "env=u_shape", "model=osfd", "total_frames=200", *fast]
    plain = train(cfg_of(*base), tmp_path / "plain")
    zero = train(cfg_of(*base, "eval.epsilon_episodes=3", "eval.epsilon=0.0"), tmp_path / "zero")
    half = train(cfg_of(*base, "eval.epsilon_episodes=3", "eval.epsilon=0.5"), tmp_path / "half")
    assert "epsilon_eval" not in plain
    assert zero["returns"] == plain["returns"] == half["returns"]  # the greedy evaluation is as it was
    assert zero["epsilon_eval"]["returns"] == plain["returns"]  # epsilon 0: the greedy episodes again
    assert zero["epsilon_eval"]["actions_sha256"] == plain["actions_sha256"]
    assert half["epsilon_eval"]["epsilon"] == 0.5 and half["epsilon_eval"]["episodes"] == 3
    assert half["epsilon_eval"]["actions_sha256"] != plain["actions_sha256"]  # half the actions drawn at random
    saved = json.loads((tmp_path / "half" / "eval.json").read_text())
    assert saved["epsilon_eval"]["returns"] == half["epsilon_eval"]["returns"]


def test_the_epsilon_evaluation_plays_pacman_whose_one_board_env_is_batched(tmp_path):
    # Pac-Man's env keeps batch [1] with one board (its spec [1, 5]): the third edition's Pac-Man runs
    # stopped here once, on a random action drawn as [1, 1, 5]
    cfg = cfg_of("env=smallGrid", "model=ann", "total_frames=200", *FAST, *Q_FAST, "eval.episodes=2",
                 "eval.max_steps=30", "eval.epsilon_episodes=2", "eval.epsilon=1.0")
    result = train(cfg, tmp_path)
    assert result["epsilon_eval"]["episodes"] == 2 and sum(result["epsilon_eval"]["action_counts"]) > 0


def test_a_bad_epsilon_is_refused_before_anything_is_built(tmp_path):
    from osfd_torchrl.errors import ConfigError

    with pytest.raises(ConfigError, match=r"eval.epsilon=1.5: a number in \[0, 1\]"):
        train(cfg_of("env=cartpole", "eval.epsilon=1.5", *FAST), tmp_path)
    assert not any(tmp_path.iterdir())
