"""A run directory cannot be corrupted: safe checkpoints, resume with the run's own config, exclusive
directories, atomic and defensive metrics truncation, a replay buffer consistent with its checkpoint."""

import json
import os
from pathlib import Path

import pytest
import torch
import yaml
from tensordict import TensorDict
from test_train import FAST, Q_FAST, _cli, cfg_of, rows

from osfd_torchrl.errors import ConfigError
from osfd_torchrl.train import train
from osfd_torchrl.training.metrics import MetricsCSV, read_metrics, truncate_logger_files
from osfd_torchrl.training.run_dir import write_text

pytestmark = pytest.mark.e2e

TINY = ["algo=dqn", "model=ann", "env=cartpole", "total_frames=200", *FAST, *Q_FAST, "checkpoint.interval=100"]


def snapshot(run: Path, skip: tuple[str, ...] = ()) -> dict[str, bytes]:
    return {str(p.relative_to(run)): p.read_bytes() for p in sorted(run.rglob("*"))
            if p.is_file() and p.name not in skip}


class _RunsCode:
    """Unpickling this calls ``os.mkdir(marker)``: what a crafted checkpoint could do instead."""

    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self):
        return os.mkdir, (str(self.marker),)


# 1. code execution from a run directory


@pytest.mark.parametrize("target", ["checkpoint", "replay buffer"])
def test_a_crafted_checkpoint_or_buffer_file_is_refused_unread_and_nothing_is_written(target, tmp_path):
    run, marker = tmp_path / "run", tmp_path / "code-ran"
    train(cfg_of(*TINY, "checkpoint.replay_buffer=true"), run)
    state = torch.load(run / "checkpoint.pt", weights_only=True)  # tensors and plain values only
    torch.load(run / state["replay"]["file"], weights_only=True)
    path = run / ("checkpoint.pt" if target == "checkpoint" else state["replay"]["file"])
    torch.save({**state, "extra": _RunsCode(marker)}, path)
    before = snapshot(run)
    with pytest.raises(ConfigError, match=r"refused unread \(torch.load weights_only=True"):
        train(cfg_of(*TINY, "checkpoint.replay_buffer=true", "resume=true", "total_frames=300"), run)
    assert not marker.exists()
    assert snapshot(run) == before  # nothing written before the checkpoint has loaded


# 3. resume uses the run's own config


def test_resume_takes_the_runs_config_refuses_a_conflicting_override_and_may_extend(tmp_path):
    run = tmp_path / "run"
    _cli(*TINY, f"hydra.run.dir={run}")  # model=ann, not the default osfd
    before = snapshot(run, skip=("train.log",))
    proc = _cli("resume=true", f"hydra.run.dir={run}", "model=osfd", check=False)
    assert proc.returncode == 2
    assert proc.stderr.strip().splitlines()[-1].startswith("error: resume: model=osfd conflicts with the run in")
    assert "(model=ann)" in proc.stderr
    proc = _cli(f"resume={run}", "algo.lr=0.5", check=False)
    assert proc.returncode == 2 and "algo.lr=0.5 conflicts with the run" in proc.stderr
    assert snapshot(run, skip=("train.log",)) == before  # config.yaml, metrics, .hydra: untouched

    _cli(f"resume={run}", "total_frames=300", "model.hidden_sizes=[32,32]")  # an agreeing override is fine
    cfg = yaml.safe_load((run / "config.yaml").read_text())
    assert cfg["model"]["family"] == "ann" and cfg["total_frames"] == 300 and cfg["resume"] is None
    ev = json.loads((run / "eval.json").read_text())
    assert ev["model"] == "ann" and ev["frames"] == 300
    assert [int(r["frames"]) for r in rows(run)] == [100, 200, 300]
    assert (run / ".hydra" / "overrides.yaml").read_bytes() == before[".hydra/overrides.yaml"]


def test_train_refuses_a_resume_config_that_differs_from_the_run_or_shortens_it(tmp_path):
    train(cfg_of(*TINY), tmp_path)
    before = snapshot(tmp_path)
    with pytest.raises(ConfigError, match=r"resume: algo.lr=0.5 differs from the run in .* \(algo.lr=0.0002\)"):
        train(cfg_of(*TINY, "algo.lr=0.5", "resume=true"), tmp_path)
    with pytest.raises(ConfigError, match="total_frames=100: the run in .* has trained 200 frames already"):
        train(cfg_of(*TINY, "total_frames=100", "resume=true"), tmp_path)
    assert snapshot(tmp_path) == before


# 4. exclusive run directories (the lock: tests/test_faults.py)


def test_a_fresh_run_refuses_a_directory_that_holds_a_run_but_not_hydras_own_record(tmp_path):
    train(cfg_of(*TINY), tmp_path / "run")
    before = snapshot(tmp_path / "run")
    with pytest.raises(ConfigError, match="already holds a run .*checkpoint.pt.*resume=true"):
        train(cfg_of(*TINY, "model=osfd"), tmp_path / "run")
    assert snapshot(tmp_path / "run") == before
    (tmp_path / "new" / ".hydra").mkdir(parents=True)  # what Hydra writes before train() runs
    (tmp_path / "new" / "train.log").write_text("")
    train(cfg_of(*TINY), tmp_path / "new")


def test_temp_files_have_unique_names_and_a_failed_write_leaves_the_old_file(tmp_path, monkeypatch):
    path = tmp_path / "eval.json"
    write_text(path, "old")
    temps = []

    def failing_replace(src, dst):
        temps.append(Path(src).name)
        raise OSError("disk full")

    monkeypatch.setattr(os, "replace", failing_replace)
    for _ in range(2):
        with pytest.raises(OSError, match="disk full"):
            write_text(path, "new")
    assert path.read_text() == "old" and len(set(temps)) == 2 and list(tmp_path.iterdir()) == [path]


# 5. metrics truncation: defensive and atomic, logs/ too


def test_truncation_keeps_good_rows_after_a_bad_line_and_drops_a_torn_last_line(tmp_path):
    path = tmp_path / "metrics.csv"
    path.write_text("frames,updates,return_mean\n100,1,0.5\n200,2,abc\nx,3,0.1\n300,3,0.7\n400,4,0.8,9\n"
                    "500,5,0.9\n350,6")  # the last line torn by a kill: no newline
    dropped = MetricsCSV(path, []).truncate_after(400)
    assert [r["frames"] for r in read_metrics(path)] == ["100", "300"]
    assert [d.split(": line ")[1].split(":")[0] for d in dropped] == ["3", "4", "6", "8"]
    assert "return_mean='abc'" in dropped[0] and "unfinished last line" in dropped[3]
    assert path.read_text().startswith("frames,updates,return_mean")


def test_truncation_replaces_the_file_whole(tmp_path, monkeypatch):
    path = tmp_path / "metrics.csv"
    path.write_text("frames,updates\n100,1\n200,2\n")
    monkeypatch.setattr(os, "replace", lambda src, dst: (_ for _ in ()).throw(OSError("killed")))
    with pytest.raises(OSError, match="killed"):
        MetricsCSV(path, []).truncate_after(100)
    assert path.read_text() == "frames,updates\n100,1\n200,2\n"


def test_the_csv_loggers_files_are_cut_back_like_the_metrics(tmp_path):
    scalars = tmp_path / "logs" / "dqn-ann" / "scalars"
    scalars.mkdir(parents=True)
    (scalars / "frames.csv").write_text("100,100.0\n200,200.0\n300,300.0\n30")
    (scalars / "loss.csv").write_text("100,0.5\nabc,1\n200,0.4\n")
    dropped = truncate_logger_files(tmp_path / "logs", 200)
    assert (scalars / "frames.csv").read_text() == "100,100.0\n200,200.0\n"
    assert (scalars / "loss.csv").read_text() == "100,0.5\n200,0.4\n"
    assert len(dropped) == 2 and "frames.csv: line 4" in dropped[0] and "loss.csv: line 2" in dropped[1]


# 6. the replay buffer and its checkpoint


@pytest.mark.parametrize("tamper", ["items", "cursor", "missing"])
def test_a_replay_buffer_that_disagrees_with_its_checkpoint_is_refused(tamper, tmp_path):
    args = [*TINY, "checkpoint.replay_buffer=true"]
    train(cfg_of(*args), tmp_path)
    meta = torch.load(tmp_path / "checkpoint.pt", weights_only=True)["replay"]
    path = tmp_path / meta["file"]
    buf = torch.load(path, weights_only=True)
    if tamper == "items":  # a dump torn between storage and writer: half the items
        buf["data"] = TensorDict(buf["data"], batch_size=[meta["items"]])[: meta["items"] // 2].to_dict()
    elif tamper == "cursor":
        buf["cursor"] += 1
    torch.save(buf, path)
    if tamper == "missing":
        path.unlink()
    with pytest.raises(ConfigError, match="replay buffer"):
        train(cfg_of(*args, "resume=true", "total_frames=300"), tmp_path)


def test_a_saved_replay_buffer_comes_back_item_for_item_after_wrapping_around(tmp_path):
    from osfd_torchrl.training.builders import build_env
    from osfd_torchrl.training.checkpoint import load_checkpoint, save_checkpoint
    from osfd_torchrl.training.collectors import make_collector
    from osfd_torchrl.training.learner import make_learner

    cfg = cfg_of(*TINY, "algo.buffer_size=150", "collector.frames_per_batch=100")
    learner = make_learner(cfg, build_env(cfg.env, 0))
    collector = make_collector(cfg, learner.policy, 200)
    for data in collector:
        learner.update(data, 0)  # store only
    collector.shutdown()
    assert learner.buffer.writer.state_dict() == {"_cursor": 50, "_write_count": 200}
    save_checkpoint(tmp_path, learner, {"frames": 200, "episodes": 0, "wall_time": 0.0}, replay=True)
    again = make_learner(cfg, build_env(cfg.env, 0))
    assert load_checkpoint(tmp_path, again, replay=True)["frames"] == 200
    assert again.buffer.writer.state_dict() == learner.buffer.writer.state_dict()
    assert (again.buffer.storage[:150] == learner.buffer.storage[:150]).all()
