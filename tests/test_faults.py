"""Fault injection: a real training process is SIGKILLed at named points (``OSFD_PAUSE_AT``, see
``osfd_torchrl/training/faults.py``), resumed each time, and the run comes out whole: frames continue
from the last checkpoint, every metrics row appears once, eval.json is valid JSON, and the checkpoint
loads with ``weights_only=True``."""

import json
import os
import signal
import subprocess
import sys
import threading
from pathlib import Path

import pytest
import torch

from osfd_torchrl.errors import ConfigError
from osfd_torchrl.training.faults import ENV
from osfd_torchrl.training.metrics import read_metrics

pytestmark = pytest.mark.e2e

ROOT = Path(__file__).parents[1]
TINY = ["env=u_shape", "model=ann", "total_frames=600", "checkpoint.interval=200", "logger.log_interval=100",
        "eval.episodes=2", "logger.progress=false", "checkpoint.replay_buffer=true", "model.hidden_sizes=[32,32]",
        "algo.init_random_frames=50", "algo.batch_size=16", "collector.num_envs=1"]  # 100-frame batches


def start(run: Path, *args: str, pause: str | None = None) -> subprocess.Popen:
    env = {k: v for k, v in os.environ.items() if k != ENV}
    env["OMP_NUM_THREADS"] = "1"
    if pause:
        env[ENV] = pause
    return subprocess.Popen([sys.executable, "-m", "osfd_torchrl.train", *args, f"hydra.run.dir={run}"], cwd=ROOT,
                            env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)


def wait_paused(proc: subprocess.Popen, timeout: float = 180) -> str:
    """The process's stderr up to its ``paused at`` line (it is then parked, ready to be killed)."""
    watchdog = threading.Timer(timeout, proc.kill)
    watchdog.start()
    lines = []
    try:
        for line in proc.stderr:
            lines.append(line)
            if line.startswith("osfd: paused at"):
                return "".join(lines)
    finally:
        watchdog.cancel()
    proc.wait()
    raise AssertionError(f"exited ({proc.returncode}) without pausing:\n" + "".join(lines[-30:]))


def kill_at(run: Path, pause: str, *args: str) -> str:
    proc = start(run, *args, pause=pause)
    try:
        out = wait_paused(proc)
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait()
        proc.stderr.close()
    assert proc.returncode == -signal.SIGKILL
    return out


def checkpoint_frames(run: Path) -> int:
    state = torch.load(run / "checkpoint.pt", weights_only=True)  # nothing but tensors and plain values
    replay = state["replay"]
    buf = torch.load(run / replay["file"], weights_only=True)
    lengths = {len(v) for v in buf["data"].values() if torch.is_tensor(v)}
    assert buf["frames"] == state["counters"]["frames"] and lengths == {replay["items"]}, (replay, lengths)
    return state["counters"]["frames"]


def frames(run: Path) -> list[int]:
    return [int(float(r["frames"])) for r in read_metrics(run / "metrics.csv")]


def logged_steps(run: Path) -> list[int]:
    (path,) = run.glob("logs/*/scalars/frames.csv")
    return [int(line.split(",")[0]) for line in path.read_text().splitlines()]


def test_sigkill_mid_collection_checkpoint_replay_dump_and_evaluation_then_resume(tmp_path):
    run = tmp_path / "run"
    kill_at(run, "collection@300", *TINY)  # batch of frames 201..300 collected, not yet stored
    assert checkpoint_frames(run) == 200 and frames(run) == [100, 200]

    out = kill_at(run, "checkpoint@400", "resume=true")  # the 400 checkpoint's temp file written, not renamed
    assert "from frame 200 of 600" in out
    assert checkpoint_frames(run) == 200 and frames(run) == [100, 200, 300, 400]
    assert list(run.glob(".checkpoint.pt.*.osfd-tmp")), "the kill left the checkpoint's temp file"

    out = kill_at(run, "replay_dump@600", "resume=true")  # the 600 buffer's temp file written, not renamed
    assert "from frame 200 of 600" in out
    assert checkpoint_frames(run) == 400 and not list(run.glob(".checkpoint.pt.*.osfd-tmp"))
    assert len(list(run.glob("replay_buffer.*.pt"))) == 1  # the 400 checkpoint's; the orphan of 400 was removed

    out = kill_at(run, "evaluation", "resume=true")  # trained and checkpointed, evaluating
    assert "from frame 400 of 600" in out
    assert checkpoint_frames(run) == 600 and not (run / "eval.json").exists()

    proc = start(run, "resume=true")
    _, err = proc.communicate(timeout=180)
    assert proc.returncode == 0, err[-3000:]
    assert "from frame 600 of 600" in err
    assert frames(run) == [100, 200, 300, 400, 500, 600]  # every row once, in order
    assert logged_steps(run) == [100, 200, 300, 400, 500, 600]  # the CSV logger's files too
    rows = read_metrics(run / "metrics.csv")
    updates = [float(r["updates"]) for r in rows]
    assert updates == sorted(updates) and updates[-1] > 0  # counters continued, never restarted
    ev = json.loads((run / "eval.json").read_text())
    assert ev["frames"] == 600 and len(ev["returns"]) == 2
    assert checkpoint_frames(run) == 600
    assert not list(run.rglob("*.osfd-tmp"))


def test_a_second_run_on_a_directory_in_use_fails_at_once(tmp_path):
    from test_train import cfg_of

    from osfd_torchrl.train import train

    run = tmp_path / "run"
    proc = start(run, *TINY, pause="collection@100")
    try:
        wait_paused(proc)
        before = (run / "metrics.csv").read_text()
        with pytest.raises(ConfigError, match="in use by another run"):
            train(cfg_of(*TINY), run)
        with pytest.raises(ConfigError, match="in use by another run"):
            train(cfg_of(*TINY, "resume=true"), run)
        assert (run / "metrics.csv").read_text() == before
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait()
        proc.stderr.close()
