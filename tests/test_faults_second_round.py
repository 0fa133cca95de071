"""Runs that survive real faults, second round (issue 38): resume after a kill past the final checkpoint
with the default 16 boards, a checkpoint that knows which model it is, and non-finite weights refused
wherever a checkpoint is read. Each through the real entry point (a subprocess)."""

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import torch
from test_faults import kill_at

from osfd_torchrl.training.config import compose_config

pytestmark = pytest.mark.e2e

ROOT = Path(__file__).parents[1]
# the default collector: 16 maze boards, 112-frame batches, so total_frames=600 stops at 672
BOARDS16 = ["env=u_shape", "total_frames=600", "checkpoint.interval=200", "logger.log_interval=112",
            "eval.episodes=2", "eval.max_steps=30", "logger.progress=false", "model.hidden_sizes=[32,32]",
            "algo.init_random_frames=50", "algo.batch_size=16"]


def _cli(module: str, *args, check=True) -> subprocess.CompletedProcess:
    """``python -m osfd_torchrl.<module> ARGS`` as a user runs it; ``check``: a non-zero exit fails the test."""
    proc = subprocess.run([sys.executable, "-m", f"osfd_torchrl.{module}", *args], cwd=ROOT, capture_output=True,
                          text=True, timeout=300)
    if check and proc.returncode != 0:
        raise AssertionError(proc.stderr[-3000:])
    return proc


def train(*args, check=True) -> subprocess.CompletedProcess:
    return _cli("train", *args, check=check)


def evaluate(*args, check=True) -> subprocess.CompletedProcess:
    return _cli("evaluate", *args, check=check)


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """Two finished default-board runs of different families (osfd, snn) on the same env and seed."""
    root = tmp_path_factory.mktemp("runs")
    for family in ("osfd", "snn"):
        train(*BOARDS16, f"model={family}", f"hydra.run.dir={root / family}")
    return root


def test_a_run_killed_in_its_final_evaluation_resumes_with_the_documented_command(tmp_path):
    run = tmp_path / "run"
    kill_at(run, "evaluation@0", *BOARDS16, "model=ann")
    state = torch.load(run / "checkpoint.pt", weights_only=True)
    assert state["counters"]["frames"] == 672 and not (run / "eval.json").exists()
    proc = train(f"resume={run}")
    assert "672" in proc.stderr and json.loads((run / "eval.json").read_text())["frames"] == 672
    # and the finished run equals an uninterrupted one
    whole = tmp_path / "whole"
    train(*BOARDS16, "model=ann", f"hydra.run.dir={whole}")
    a, b = (json.loads((d / "eval.json").read_text()) for d in (run, whole))
    assert a["returns"] == b["returns"] and a["actions_sha256"] == b["actions_sha256"]


def test_resume_still_refuses_to_shorten_a_run(runs, tmp_path):
    run = tmp_path / "osfd"
    shutil.copytree(runs / "osfd", run)
    proc = train(f"resume={run}", "total_frames=300", check=False)
    errors = [ln for ln in proc.stderr.splitlines() if ln.startswith("error:")]
    assert proc.returncode == 2 and len(errors) == 1 and "resume can extend a run, not shorten it" in errors[0]
    assert proc.stderr.strip().splitlines()[-1] == errors[0]


@pytest.mark.parametrize("source, target", [("snn", "osfd"), ("osfd", "snn")])
def test_a_checkpoint_of_another_model_is_refused_naming_what_differs(runs, tmp_path, source, target):
    run = tmp_path / target
    shutil.copytree(runs / target, run)
    shutil.copy2(runs / source / "checkpoint.pt", run / "checkpoint.pt")
    before = {p.name: p.read_bytes() for p in run.iterdir() if p.is_file()}
    for proc in (evaluate(str(run), check=False), train(f"resume={run}", "total_frames=900", check=False)):
        assert proc.returncode == 2, proc.stderr[-2000:]
        line = proc.stderr.strip().splitlines()[-1]
        assert line.startswith("error:") and f"model.family={source}" in line and f"model.family={target}" in line
    assert {p.name: p.read_bytes() for p in run.iterdir() if p.is_file()} == before  # nothing changed


def test_a_checkpoint_that_does_not_fit_names_the_parameter(runs, tmp_path):
    run = tmp_path / "osfd"
    shutil.copytree(runs / "osfd", run)
    state = torch.load(run / "checkpoint.pt", weights_only=True)
    state.pop("model", None)  # as a checkpoint written before it knew its model
    key = next(k for k in state["learner"]["loss"] if k.endswith("weight"))
    w = state["learner"]["loss"][key]
    state["learner"]["loss"][key] = torch.zeros(w.shape[0] + 1, *w.shape[1:])
    torch.save(state, run / "checkpoint.pt")
    proc = evaluate(str(run), check=False)
    assert proc.returncode == 2 and key.split(".", 1)[-1] in proc.stderr.strip().splitlines()[-1]


@pytest.mark.parametrize("entry", ["evaluate", "resume", "export"])
def test_non_finite_weights_are_refused_naming_the_tensor(runs, tmp_path, entry):
    run = tmp_path / "osfd"
    shutil.copytree(runs / "osfd", run)
    state = torch.load(run / "checkpoint.pt", weights_only=True)
    key = next(k for k in state["learner"]["loss"] if k.endswith("weight"))
    state["learner"]["loss"][key][0, 0] = float("nan")
    torch.save(state, run / "checkpoint.pt")
    before = sorted(p.name for p in run.rglob("*"))
    if entry == "evaluate":
        proc = evaluate(str(run), check=False)
    elif entry == "resume":
        proc = train(f"resume={run}", "total_frames=900", check=False)
    else:
        proc = subprocess.run([sys.executable, "-m", "osfd_torchrl.export", str(run), "--freeze-tau"], cwd=ROOT,
                              capture_output=True, text=True, timeout=300)
    assert proc.returncode == 2, proc.stderr[-2000:]
    line = proc.stderr.strip().splitlines()[-1]
    assert line.startswith("error:") and "non-finite" in line and key in line
    assert sorted(p.name for p in run.rglob("*")) == before  # no file left behind


@pytest.mark.parametrize("entry", ["evaluate", "resume"])
def test_a_model_option_missing_from_the_config_is_refused_not_defaulted(runs, tmp_path, entry):
    import yaml

    run = tmp_path / "osfd"
    shutil.copytree(runs / "osfd", run)
    cfg = yaml.safe_load((run / "config.yaml").read_text())
    del cfg["model"]["tau_min"], cfg["model"]["tau_max"]
    (run / "config.yaml").write_text(yaml.safe_dump(cfg))
    proc = evaluate(str(run), check=False) if entry == "evaluate" else train(f"resume={run}", "total_frames=900",
                                                                             check=False)
    assert proc.returncode == 2, proc.stderr[-2000:]
    line = proc.stderr.strip().splitlines()[-1]
    assert line.startswith("error:") and "model.tau_max, model.tau_min missing" in line


def test_evaluations_with_other_options_never_overwrite_each_other(runs, tmp_path):
    run = tmp_path / "osfd"
    shutil.copytree(runs / "osfd", run)
    evaluate(str(run))
    evaluate(str(run), "--max-steps", "5")
    evaluate(str(run), "--episodes", "1")
    files = sorted(p.name for p in (run / "evaluate").glob("*.json"))
    assert len(files) == 3, files
    default = json.loads((run / "evaluate" / "seed10000.json").read_text())
    assert default["returns"] == json.loads((run / "eval.json").read_text())["returns"]
    short = json.loads((run / "evaluate" / "seed10000-max_steps5.json").read_text())
    assert max(short["lengths"]) <= 5 and short["max_steps"] == 5


def test_the_report_refuses_to_average_unlike_runs_naming_the_difference(tmp_path):
    import yaml
    from test_report import make_run

    a = make_run(tmp_path / "runs", "a", seed=0, ret=0.5)
    b = make_run(tmp_path / "runs", "b", seed=1, ret=0.9)
    for d, frames in ((a, 672), (b, 1500)):
        cfg = yaml.safe_load((d / "config.yaml").read_text())
        cfg["total_frames"] = frames
        (d / "config.yaml").write_text(yaml.safe_dump(cfg))
    proc = subprocess.run([sys.executable, "-m", "osfd_torchrl.report", str(tmp_path / "runs"), "--out",
                           str(tmp_path / "out")], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2 and not (tmp_path / "out" / "report.md").exists()
    line = proc.stderr.strip().splitlines()[-1]
    assert line.startswith("error:") and "differ in total_frames" in line and "672" in line and "1500" in line


def test_a_key_that_older_runs_lack_does_not_split_a_cell(tmp_path):
    import yaml
    from test_report import make_run

    from osfd_torchrl.report.collect import find_runs

    a = make_run(tmp_path / "runs", "a", seed=0, ret=0.5)
    make_run(tmp_path / "runs", "b", seed=1, ret=0.9)
    cfg = yaml.safe_load((a / "config.yaml").read_text())
    cfg["algo"]["reward_scale"] = 1.0  # added after run b was written
    cfg["device"] = "cuda"  # where it ran, not what
    (a / "config.yaml").write_text(yaml.safe_dump(cfg))
    assert len(find_runs(tmp_path / "runs")) == 2


def _train_until_a_checkpoint(run: Path) -> subprocess.Popen:
    """A real training process, returned once its first checkpoint is on disk (it is then mid-training)."""
    import time

    proc = subprocess.Popen([sys.executable, "-m", "osfd_torchrl.train", *BOARDS16, "model=ann", "total_frames=20000",
                             "checkpoint.interval=112", f"hydra.run.dir={run}"], cwd=ROOT,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    deadline = time.time() + 180
    while not (run / "checkpoint.pt").exists():
        assert proc.poll() is None and time.time() < deadline, "training stopped before its first checkpoint"
        time.sleep(0.2)
    time.sleep(1.0)
    return proc


@pytest.mark.parametrize("signum, code, word", [("SIGINT", 130, "interrupted (Ctrl-C)"),
                                                ("SIGTERM", 143, "terminated (SIGTERM)")])
def test_a_stopped_run_says_in_one_line_where_it_resumes_from(tmp_path, signum, code, word):
    import signal

    run = tmp_path / "run"
    proc = _train_until_a_checkpoint(run)
    proc.send_signal(getattr(signal, signum))
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == code, err[-2000:]
    assert "Traceback" not in err
    last = err.strip().splitlines()[-1]
    assert last.startswith(f"{word}: resume with `python -m osfd_torchrl.train resume={run}` (from its checkpoint at")
    resumed = train(f"resume={run}")  # the printed command, as printed
    assert json.loads((run / "eval.json").read_text())["frames"] >= 20000, resumed.stderr[-500:]


def test_a_checkpoint_that_cannot_be_written_is_one_line_and_the_old_one_survives(tmp_path):
    import resource

    run = tmp_path / "run"
    train(*BOARDS16, "model=ann", "total_frames=300", "checkpoint.interval=112", f"hydra.run.dir={run}")
    old = (run / "checkpoint.pt").read_bytes()
    limit = len(old) // 2  # the next checkpoint.pt cannot be written whole

    def cap():
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))

    proc = subprocess.run([sys.executable, "-m", "osfd_torchrl.train", f"resume={run}", "total_frames=900"], cwd=ROOT,
                          capture_output=True, text=True, timeout=300, preexec_fn=cap)
    assert proc.returncode == 1, proc.stderr[-2000:]
    assert "Traceback" not in proc.stderr
    last = proc.stderr.strip().splitlines()[-1]
    assert last.startswith(f"error: {run / 'checkpoint.pt'}: could not be written (the write stopped part-way")
    assert "is unchanged; resume with" in last and (run / "checkpoint.pt").read_bytes() == old
    assert not list(run.glob(".checkpoint.pt.*"))  # no temp file left


# ------------------------------------------------------------------ the core in custom pipelines
def _step_td(core, batch: int, dtype=torch.float32):
    from tensordict import TensorDict

    td = TensorDict({"observation": torch.rand(batch, *core.input_shape),
                     "is_init": torch.zeros(batch, 1, dtype=torch.bool)}, [batch])
    for k in core.state_keys:
        td[k] = torch.zeros(batch, *core._state_shapes[k], dtype=dtype)
    return td


def test_a_state_of_another_dtype_is_refused_naming_the_key():
    from osfd_torchrl import make_model

    core = make_model("osfd", (6, 3, 3), 4, backbone="grid")
    with pytest.raises(TypeError, match="state 'lif_v' is torch.float64, the core computes in torch.float32"):
        core(_step_td(core, 2, torch.float64))


@pytest.mark.parametrize("grad", [False, True])
def test_a_grid_core_takes_an_empty_batch(grad):
    from torchrl.modules import set_recurrent_mode

    from osfd_torchrl import make_model

    core = make_model("osfd", (6, 3, 3), 4, backbone="grid")
    with torch.set_grad_enabled(grad):
        out = core(_step_td(core, 0))
        assert out["action_value"].shape == (0, 4)
        assert all(out["next", k].shape == (0, *core._state_shapes[k]) for k in core.state_keys)
        with set_recurrent_mode(True):
            assert core(_step_td(core, 0).unsqueeze(-1))["action_value"].shape == (0, 1, 4)
        if grad:
            out["action_value"].sum().backward()


def test_check_finite_refuses_a_nan_input_or_state_naming_it_and_is_off_by_default():
    from osfd_torchrl import make_model

    torch.manual_seed(0)
    core = make_model("osfd", (4,), 2, hidden_sizes=(8,))
    core.check_finite = True  # a custom pipeline's switch (LIFCore(check_finite=True) at construction)
    td = _step_td(core, 3)
    td["observation"][1, 2] = float("nan")
    with pytest.raises(ValueError, match="'observation' holds a NaN or an infinity"):
        core(td.clone())
    td = _step_td(core, 3)
    td["lif_psi"][0, 0] = float("inf")
    with pytest.raises(ValueError, match="'lif_psi' holds a NaN"):
        core(td)
    quiet = make_model("osfd", (4,), 2, hidden_sizes=(8,))
    nan = _step_td(quiet, 1)
    nan["observation"][0, 0] = float("nan")
    quiet(nan)  # off: the caller's guard, not the core's


def test_a_replay_buffer_that_cannot_fit_is_refused_before_anything_is_written(tmp_path):
    run = tmp_path / "run"
    proc = train("env=mediumClassic", "model=osfd", "algo.buffer_size=1000000000", "total_frames=1000000000",
                 f"hydra.run.dir={run}", check=False)
    assert proc.returncode == 2, proc.stderr[-2000:]
    line = proc.stderr.strip().splitlines()[-1]
    assert line.startswith("error: algo.buffer_size=1000000000: the replay buffer would hold 1,000,000,000 "
                           "transitions of 8,936 bytes") and "of memory; at most" in line
    assert not (run / "config.yaml").exists() and not (run / "run.json").exists()


def test_the_replay_estimate_is_what_the_buffer_takes():
    import warnings

    from osfd_torchrl.training.builders import build_env
    from osfd_torchrl.training.learner import make_learner

    warnings.filterwarnings("ignore")
    for half in ("false", "true"):
        cfg = compose_config("env=mediumClassic", "model=osfd", "algo.buffer_size=64", f"algo.replay.half_state={half}")
        env = build_env(cfg.env, 0, 4)
        learner = make_learner(cfg, env)
        from torchrl.collectors import Collector
        from torchrl.envs.utils import step_mdp  # noqa: F401 - a collected batch, as training stores it

        collector = Collector(env, learner.policy, frames_per_batch=64, total_frames=64,
                              auto_register_policy_transforms=True)
        data = next(iter(collector))
        collector.shutdown()
        learner._store(data)
        stored = learner.buffer.storage._storage
        taken = sum(t.numel() * t.element_size() for t in stored.values(True, True)) // 64
        assert learner.replay_item_bytes(env) == taken, half


def _kill_resume_at(run: Path, pause: str) -> str:
    """``python -m osfd_torchrl.train resume=RUN`` alone (the README's command), parked at ``pause`` and
    SIGKILLed there; returns its stderr up to the pause."""
    import os
    import signal

    from test_faults import wait_paused

    from osfd_torchrl.training.faults import ENV

    env = {**{k: v for k, v in os.environ.items() if k != ENV}, ENV: pause, "OMP_NUM_THREADS": "1"}
    proc = subprocess.Popen([sys.executable, "-m", "osfd_torchrl.train", f"resume={run}"], cwd=ROOT, env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    try:
        return wait_paused(proc)
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait()
        proc.stderr.close()


def test_sigkill_at_every_phase_with_the_default_16_boards_resumes_with_the_readme_command(tmp_path):
    from test_faults import checkpoint_frames, frames

    run = tmp_path / "run"
    args = [*BOARDS16, "model=osfd", "checkpoint.replay_buffer=true"]
    kill_at(run, "collection@300", *args)  # the 336-frame batch collected, not stored; checkpoint at 224
    assert checkpoint_frames(run) == 224
    assert "from frame 224 of 600" in _kill_resume_at(run, "checkpoint@400")  # the 448 checkpoint's temp file
    assert checkpoint_frames(run) == 224
    assert "from frame 224 of 600" in _kill_resume_at(run, "replay_dump@600")  # the 672 buffer's temp file
    assert checkpoint_frames(run) == 448
    assert "from frame 448 of 600" in _kill_resume_at(run, "evaluation")  # trained to 672, checkpointed
    assert checkpoint_frames(run) == 672 and not (run / "eval.json").exists()
    done = train(f"resume={run}")
    assert "from frame 672 of 600" in done.stderr
    assert frames(run) == [112, 224, 336, 448, 560, 672]  # every row once, in order
    assert json.loads((run / "eval.json").read_text())["frames"] == 672
    assert not list(run.rglob("*.osfd-tmp"))


# ------------------------------------------------------------------ a real full disk, a real read-only file system
@pytest.fixture
def small_fs(tmp_path):
    """A tmpfs of 48 MB mounted at ``tmp_path / "fs"`` (needs the privilege to mount: skipped without it),
    and a function that remounts it read-only."""
    where = tmp_path / "fs"
    where.mkdir()
    if subprocess.run(["mount", "-t", "tmpfs", "-o", "size=48m", "tmpfs", str(where)], capture_output=True).returncode:
        pytest.skip("mounting a tmpfs needs privileges this machine does not give")
    try:
        yield where, lambda: subprocess.run(["mount", "-o", "remount,ro", str(where)], check=True)
    finally:
        subprocess.run(["umount", "-l", str(where)], capture_output=True)


def test_a_read_only_run_directory_is_one_line_for_resume_and_evaluate(small_fs):
    fs, read_only = small_fs
    run = fs / "run"
    train(*BOARDS16, "model=ann", "total_frames=300", f"hydra.run.dir={run}")
    read_only()
    proc = train(f"resume={run}", "total_frames=900", check=False)
    assert proc.returncode == 1 and "Traceback" not in proc.stderr, proc.stderr[-2000:]
    assert proc.stderr.strip().splitlines()[-1].startswith(f"error: {run}: cannot take the run's lock "
                                                           "(Read-only file system)")
    proc = evaluate(str(run), check=False)
    assert proc.returncode == 1 and "Traceback" not in proc.stderr
    assert proc.stderr.strip().splitlines()[-1] == (f"error: {run / 'evaluate'}: cannot write the result "
                                                    "(Read-only file system); --out DIR writes it elsewhere")


def test_a_disk_that_fills_while_checkpointing_is_one_line_and_the_old_checkpoint_survives(small_fs):
    fs, _ = small_fs
    run = fs / "run"
    train(*BOARDS16, "model=ann", "total_frames=300", "checkpoint.interval=112", f"hydra.run.dir={run}")
    old = (run / "checkpoint.pt").read_bytes()
    ballast = fs / "ballast"
    free = __import__("shutil").disk_usage(fs).free
    ballast.write_bytes(b"\0" * max(free - len(old) // 2, 0))  # room for half a checkpoint
    proc = train(f"resume={run}", "total_frames=900", "checkpoint.replay_buffer=false", check=False)
    assert proc.returncode == 1 and "Traceback" not in proc.stderr, proc.stderr[-2000:]
    last = proc.stderr.strip().splitlines()[-1]
    assert last.startswith("error: ") and "could not be written" in last and "is unchanged" in last, last
    assert (run / "checkpoint.pt").read_bytes() == old and not list(run.glob(".*.osfd-tmp"))


def test_a_replay_buffer_of_another_state_layout_is_refused_naming_the_keys(tmp_path):
    # a finished OSFD run with its buffer, then the buffer file rewritten as a version before the packed state
    # wrote it (one key per layer: lif_v0, lif_v1, lif_psi0, lif_psi1 instead of lif_v, lif_psi)
    run = tmp_path / "run"
    train(*BOARDS16, "model=osfd", "checkpoint.replay_buffer=true", f"hydra.run.dir={run}")
    state = torch.load(run / "checkpoint.pt", weights_only=True)
    path = run / state["replay"]["file"]
    buf = torch.load(path, weights_only=True)
    for kind in ("v", "psi"):
        packed = buf["data"].pop(f"lif_{kind}")
        for i, part in enumerate(packed.split(32, -1)):  # two LIF layers of 32 (model.hidden_sizes=[32,32])
            buf["data"][f"lif_{kind}{i}"] = part
    torch.save(buf, path)
    before = {p.name: p.read_bytes() for p in run.iterdir() if p.is_file()}
    proc = train(f"resume={run}", "total_frames=900", check=False)
    errors = [ln for ln in proc.stderr.splitlines() if ln.startswith("error:")]
    assert proc.returncode == 2 and len(errors) == 1, proc.stderr[-2000:]
    assert "does not hold this run's keys" in errors[0] and "lif_v0" in errors[0] and "'lif_v'" in errors[0]
    assert {p.name: p.read_bytes() for p in run.iterdir() if p.is_file()} == before  # nothing written or lost
