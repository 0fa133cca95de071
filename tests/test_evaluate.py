"""After training: load_policy / load_env, python -m osfd_torchrl.evaluate, episode videos of every env
family, the maze's top-down picture, refusing a crafted checkpoint, labelled figures and the report's GIFs."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch
import yaml

from osfd_torchrl.errors import ConfigError
from osfd_torchrl.training.config import compose_config

FAST = ["model.hidden_sizes=[32,32]", "logger.progress=false", "logger.log_interval=100", "checkpoint.interval=0",
        "collector.frames_per_batch=50", "eval.episodes=2"]
RUNS = {  # a spiking Q-network on the maze (with the training's own videos) and a spiking PPO actor on Pac-Man
    "maze": ["algo=dqn", "model=osfd", "env=u_shape", "total_frames=300", "algo.init_random_frames=50",
             "algo.batch_size=16", "eval.max_steps=40", "eval.video=true"],
    "pacman": ["algo=ppo", "model=osfd", "env=smallGrid", "total_frames=100", "algo.num_envs=2",
               "algo.rollout_len=25", "algo.epochs=2", "algo.minibatch_rows=1"],
}


def cfg_of(*overrides):
    return compose_config(*overrides)


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    from osfd_torchrl.train import train

    out = {}
    for name, overrides in RUNS.items():
        torch.manual_seed(0)
        out[name] = tmp_path_factory.mktemp(name)
        train(cfg_of(*FAST, *overrides), out[name])
    return out


def decode(path: Path) -> np.ndarray:
    import imageio.v3 as iio

    return iio.imread(path, index=None)


# ------------------------------------------------------------------ load_policy / load_env
@pytest.mark.parametrize("name", list(RUNS))
def test_load_policy_reproduces_the_runs_own_evaluation_exactly(runs, name):
    from torchrl.modules.utils import get_primers_from_module

    from osfd_torchrl import load_env, load_policy
    from osfd_torchrl.training.evaluate import metered_evaluation

    run = runs[name]
    saved = json.loads((run / "eval.json").read_text())
    policy = load_policy(run)
    primer = get_primers_from_module(policy)
    assert set(primer.primers.keys()) >= {"actor_v" if name == "pacman" else "lif_v"}
    cfg = policy.config
    result, _ = metered_evaluation(load_env(run), policy, cfg.eval.episodes, cfg.eval.max_steps, networks=policy.policy)
    assert result["returns"] == saved["returns"] and result["lengths"] == saved["lengths"]
    assert result.get("successes") == saved.get("successes")
    assert result["action_counts"] == saved["action_counts"] and sum(saved["action_counts"]) == sum(saved["lengths"])
    assert result["actions_sha256"] == saved["actions_sha256"]
    assert result["energy"] == saved["energy"]  # every synaptic operation of every decision: the same activity

    with torch.no_grad():  # the check can fail: other weights act (and spike) otherwise
        next(policy.parameters()).mul_(3.0)
    other, _ = metered_evaluation(load_env(run), policy, cfg.eval.episodes, cfg.eval.max_steps,
                                  networks=policy.policy)
    assert other["energy"]["acs_per_decision"] != saved["energy"]["acs_per_decision"]


def test_the_evaluation_counts_actions_and_a_policy_blind_to_its_observation_has_share_one():
    from torchrl.envs import GymEnv
    from torchrl.envs.utils import RandomPolicy

    from osfd_torchrl.envs.factory import make_env
    from osfd_torchrl.training.evaluate import evaluate

    def always_3(td):  # one action whatever the observation
        return td.set("action", torch.nn.functional.one_hot(torch.tensor(3), 4))

    blind = evaluate(make_env("maze:u_shape", seed=0), always_3, 2, 30)
    assert blind["action_counts"] == [0, 0, 0, sum(blind["lengths"])] and blind["top_action_share"] == 1.0
    assert evaluate(make_env("maze:u_shape", seed=0), always_3, 2, 30)["actions_sha256"] == blind["actions_sha256"]
    torch.manual_seed(0)
    env = make_env("maze:u_shape", seed=0)
    rand = evaluate(env, RandomPolicy(env.action_spec), 2, 30)
    assert sum(rand["action_counts"]) == sum(rand["lengths"]) and min(rand["action_counts"]) > 0
    assert rand["top_action_share"] < 0.5 and rand["actions_sha256"] != blind["actions_sha256"]
    index = GymEnv("CartPole-v1", categorical_action_encoding=True)  # an action index, not one-hot
    index.set_seed(0)
    left = evaluate(index, lambda td: td.set("action", torch.tensor(0)), 1, 50)
    assert left["action_counts"] == [left["lengths"][0], 0] and left["top_action_share"] == 1.0
    pendulum = make_env("Pendulum-v1", seed=0)  # a continuous action: nothing to count
    assert "action_counts" not in evaluate(pendulum, RandomPolicy(pendulum.action_spec), 1, 5)


def test_a_loaded_policy_runs_in_a_plain_rollout_and_a_collector(runs):
    from torchrl.collectors import Collector
    from torchrl.modules.utils import get_primers_from_module

    from osfd_torchrl import load_env, load_policy

    policy = load_policy(runs["maze"])
    assert policy.frames >= 300 and policy.deterministic
    env = load_env(runs["maze"], seed=3)
    env.append_transform(get_primers_from_module(policy))
    data = env.rollout(20, policy, break_when_any_done=True)
    assert not data["action"].requires_grad and ("next", "lif_v") in data.keys(True)
    again = load_env(runs["maze"], seed=3)
    again.append_transform(get_primers_from_module(policy))
    assert (again.rollout(20, policy, break_when_any_done=True)["action"] == data["action"]).all()

    batched = load_env(runs["maze"], num_envs=4)  # the 16-board BatchedMazeEnv of training, with 4 boards
    collector = Collector(batched, policy, frames_per_batch=40, total_frames=40, auto_register_policy_transforms=True)
    batch = next(iter(collector))
    collector.shutdown()
    assert batch.numel() == 40 and ("next", "lif_psi") in batch.keys(True)
    stochastic = load_policy(runs["maze"], deterministic=False)  # epsilon-greedy at the run's final epsilon
    saved = torch.load(runs["maze"] / "checkpoint.pt", weights_only=True)["learner"]["explore"]["eps"]
    assert not stochastic.deterministic and float(stochastic.policy[-1].eps) == float(saved) < 1.0


def test_env_overrides_are_checked_and_a_misfit_observation_is_refused(runs):
    from osfd_torchrl import load_env, load_policy
    from osfd_torchrl.training.load import check_env_fits

    policy = load_policy(runs["pacman"])
    env = load_env(runs["pacman"], radius=2, max_steps="50")
    assert tuple(env.observation_spec["observation"].shape[-2:]) == (5, 5)
    with pytest.raises(ConfigError, match=r"takes observations of shape \[6, 3, 3\], this env gives \[6, 5, 5\]"):
        check_env_fits(policy, env)
    check_env_fits(policy, load_env(runs["pacman"], layout="mediumClassic"))  # same window, another board
    with pytest.raises(ConfigError, match=r"env.radius=9: null or an integer in 1..4"):
        load_env(runs["pacman"], radius=9)
    with pytest.raises(ConfigError, match=r"env.task=g1: not a key of this run's env.*layout"):
        load_env(runs["pacman"], task="g1")
    with pytest.raises(ConfigError, match="env.kind=maze: cannot change"):
        load_env(runs["pacman"], kind="maze")


# ------------------------------------------------------------------ refusing bad run directories
def test_a_crafted_pickled_checkpoint_is_refused_not_executed(runs, tmp_path, capsys):
    from osfd_torchrl import load_policy
    from osfd_torchrl.evaluate import main

    marker = tmp_path / "was_executed"

    class Payload:
        def __reduce__(self):
            return (Path.touch, (marker,))

    run = tmp_path / "run"
    run.mkdir()
    (run / "config.yaml").write_text((runs["maze"] / "config.yaml").read_text())
    torch.save({"format": 2, "learner": Payload()}, run / "checkpoint.pt")
    with pytest.raises(ConfigError, match=r"checkpoint\.pt: holds more than tensors and plain values, refused unread"):
        load_policy(run)
    assert main([str(run)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "checkpoint.pt" in err and "refused unread" in err
    assert not marker.exists()
    torch.load(run / "checkpoint.pt", weights_only=False)  # the payload is live: an unsafe load runs it
    assert marker.exists()


@pytest.mark.parametrize("case, match", [
    ("no_dir", r"nowhere: no such run directory"),
    ("no_config", r"config\.yaml: missing \(not a run directory"),
    ("bad_yaml", r"config\.yaml: not readable YAML"),
    ("not_a_run", r"config\.yaml: not an osfd_torchrl run config"),
    ("bad_value", r"config\.yaml: model\.hidden_sizes=\[\]: a non-empty list"),
    ("no_checkpoint", r"checkpoint\.pt: missing"),
    ("garbage_checkpoint", r"checkpoint\.pt: not a readable checkpoint"),
    ("old_format", r"checkpoint\.pt: checkpoint format 1, this version reads format 2"),
    ("other_networks", r"checkpoint\.pt: the checkpoint of another model \(model\.hidden_sizes=\[32, 32\]\); "
                       r".*config\.yaml says model\.hidden_sizes=\[16, 16\]"),
])
def test_a_missing_or_malformed_run_directory_is_one_error_naming_the_file(runs, tmp_path, case, match):
    from osfd_torchrl import load_policy

    run = tmp_path / ("nowhere" if case == "no_dir" else "run")
    config = (runs["maze"] / "config.yaml").read_text()
    if case != "no_dir":
        run.mkdir()
        (run / "checkpoint.pt").write_bytes((runs["maze"] / "checkpoint.pt").read_bytes())
    if case in ("bad_yaml", "not_a_run", "bad_value", "other_networks"):
        cfg = yaml.safe_load(config)
        if case == "bad_value":
            cfg["model"]["hidden_sizes"] = []
        if case == "other_networks":
            cfg["model"]["hidden_sizes"] = [16, 16]
        text = {"bad_yaml": "algo: [unclosed\n", "not_a_run": "just: text\n"}.get(case, yaml.safe_dump(cfg))
        (run / "config.yaml").write_text(text)
    elif case not in ("no_dir", "no_config"):
        (run / "config.yaml").write_text(config)
    if case == "no_checkpoint":
        (run / "checkpoint.pt").unlink()
    if case == "garbage_checkpoint":
        (run / "checkpoint.pt").write_bytes(b"not a zip file at all")
    if case == "old_format":
        torch.save({"format": 1, "learner": {}}, run / "checkpoint.pt")
    with pytest.raises(ConfigError, match=match) as info:
        load_policy(run)
    assert "\n" not in str(info.value)


# ------------------------------------------------------------------ the command line
@pytest.mark.parametrize("name", list(RUNS))
def test_evaluate_video_writes_one_decodable_video_per_episode(runs, name, capsys):
    from osfd_torchrl.evaluate import main

    run = runs[name]
    assert main([str(run), "--video", "--episodes", "2"]) == 0
    line = capsys.readouterr().out.strip()
    assert "2 episodes" in line and "nJ per decision" in line and "2 videos" in line
    result = json.loads((run / "evaluate" / "seed10000.json").read_text())
    saved = json.loads((run / "eval.json").read_text())
    assert result["returns"] == saved["returns"] and result["lengths"] == saved["lengths"]  # the same episodes
    assert result["energy"]["energy_pj_per_decision"] > 0 and "success_rate" in result
    assert [v["file"] for v in result["videos"]] == ["seed10000/episode_000.gif", "seed10000/episode_001.gif"]
    for video, length in zip(result["videos"], result["lengths"]):
        frames = decode(run / "evaluate" / video["file"])
        assert frames.shape == (video["frames"], video["height"], video["width"], 3)
        assert video["frames"] == length + 1  # one picture before each decision and the final state
        assert video["width"] % 16 == 0 and video["height"] % 16 == 0
        assert len({f.tobytes() for f in frames}) == len(frames)  # the step counter alone tells them apart
        assert np.abs(frames[0, : video["width"] // 2].astype(int) - frames[-1, : video["width"] // 2]).sum() > 0


def test_evaluate_seed_and_overrides_name_their_own_result(runs, capsys):
    from osfd_torchrl.evaluate import main

    assert main([str(runs["pacman"]), "--seed", "7", "radius=1", "--episodes", "1"]) == 0
    result = json.loads((runs["pacman"] / "evaluate" / "seed7-radius=1-episodes1.json").read_text())  # its options
    assert result["seed"] == 7 and result["episodes"] == 1 and result["overrides"] == {"radius": "1"}
    assert "videos" not in result


def test_evaluate_epsilon_replays_the_runs_own_epsilon_greedy_evaluation(tmp_path, capsys):
    from osfd_torchrl.evaluate import main
    from osfd_torchrl.train import train

    torch.manual_seed(0)
    run = tmp_path / "run"
    train(cfg_of(*FAST, *RUNS["maze"][:-1], "eval.epsilon_episodes=3", "eval.epsilon=0.5"), run)
    saved = json.loads((run / "eval.json").read_text())
    seed = saved["seed"] + 10000
    assert main([str(run), "--epsilon", "0.5"]) == 0
    again = json.loads((run / "evaluate" / f"seed{seed}-epsilon0.5.json").read_text())
    assert again["returns"] == saved["epsilon_eval"]["returns"] and again["episodes"] == 3
    assert again["actions_sha256"] == saved["epsilon_eval"]["actions_sha256"]
    assert again["epsilon"] == 0.5 and again["deterministic"] is False
    assert main([str(run), "--epsilon", "0"]) == 0  # epsilon 0: the greedy actions of the run's boards
    greedy = json.loads((run / "evaluate" / f"seed{seed}-epsilon0.json").read_text())
    assert greedy["actions_sha256"] != again["actions_sha256"]
    assert greedy["returns"][:2] == saved["returns"] and saved["episodes"] == 2  # the same boards, greedily


@pytest.mark.parametrize("argv, match", [
    (["--episodes", "0"], "argument --episodes: '0': an integer >= 1"),
    (["--seed", "-1"], "argument --seed: '-1': an integer in 0..4294967295"),
    (["--fps", "fast"], "argument --fps: 'fast': a number in (0, 120]"),
    (["--video-format", "avi"], "argument --video-format: invalid choice: 'avi'"),
    (["radius=9"], "env.radius=9: null or an integer in 1..4"),
    (["colour=red"], "env.colour=red: not a key of this run's env"),
    (["radius"], "'radius': an env override is KEY=VALUE"),
    (["--epsilon", "1.5"], "argument --epsilon: '1.5': a number in [0, 1]"),
    (["--epsilon", "0.1", "--stochastic"], "--epsilon and --stochastic: pick one"),
])
def test_bad_values_are_one_line_errors_naming_what_was_wrong(runs, capsys, argv, match):
    from osfd_torchrl.evaluate import main

    try:
        code = main([str(runs["pacman"]), *argv])
    except SystemExit as exit_:  # argparse's own checks
        code = exit_.code
    err = capsys.readouterr().err.strip()
    assert code == 2 and err.startswith("error: ") and "\n" not in err and match in err


def test_help_names_the_command_and_its_options(capsys):
    from osfd_torchrl.evaluate import main

    with pytest.raises(SystemExit) as exit_:
        main(["--help"])
    out = capsys.readouterr().out
    assert exit_.value.code == 0 and "RUN_DIR" in out and "--video" in out and "KEY=VALUE" in out


def test_mp4_without_an_encoder_is_one_clear_error(monkeypatch, tmp_path):
    from osfd_torchrl.training import video

    monkeypatch.setattr(video, "_mp4_plugin", lambda: None)
    with pytest.raises(ConfigError, match=r"mp4 needs imageio-ffmpeg \(pip install imageio-ffmpeg\)"):
        video.check_video_format("mp4")


# ------------------------------------------------------------------ frames
def _ball_centre(img: np.ndarray) -> tuple[float, float]:
    from osfd_torchrl.envs.maze.render import COLOURS

    rows, cols = np.nonzero((img == COLOURS["ball"]).all(-1))
    assert len(rows) > 20, "no ball drawn"
    return rows.mean() + 0.5, cols.mean() + 0.5


def test_the_maze_top_down_frame_shows_the_ball_where_the_simulator_says_it_is():
    from osfd_torchrl.envs import BatchedMazeEnv, MazeEnv
    from osfd_torchrl.envs.maze.render import COLOURS, world_to_pixel

    env = MazeEnv("u_shape", render_mode="rgb_array", radius=1)  # no OpenGL context here
    env.reset(seed=0)
    seen = []
    for action in [1, 1, 1, 1, 2, 2, 2, 3, 3]:  # east along the top corridor, then south, then west
        env.step(action)
        img = env.render()
        assert img.shape == (5 * 32, 5 * 32, 3) and img.dtype == np.uint8
        xy = env.sim.point_env.data.qpos[:2]  # the simulator's own state
        row, col = world_to_pixel(xy, 5, 5, 32)
        got = _ball_centre(img)
        assert abs(got[0] - row) < 0.75 and abs(got[1] - col) < 0.75, (xy, got, (row, col))
        seen.append(got)
    assert np.ptp(np.array(seen), axis=0).min() > 32  # the ball crossed cells in both directions
    gr, gc = world_to_pixel(env.sim.goal, 5, 5, 32)
    assert tuple(img[int(gr), int(gc)]) != COLOURS["floor"]  # the goal zone is drawn

    batched = BatchedMazeEnv("spiral", num_envs=2, seed=4)
    xy = batched.boards.engine.qpos[1, :2].copy()
    row, col = world_to_pixel(xy, 10, 9, 16)
    got = _ball_centre(batched.render(1, cell=16))
    assert abs(got[0] - row) < 0.75 and abs(got[1] - col) < 0.75
    with pytest.raises(ValueError, match=r"board must be an integer in 0..1"):
        batched.render(2)


def test_the_observation_window_is_outlined_around_the_balls_cell():
    from osfd_torchrl.envs.maze.render import COLOURS, top_down

    walls = np.zeros((7, 7))
    img = top_down(walls, goal_xy=(2.0, 2.0), ball_xy=(0.0, 0.0), radius=1, cell=10)  # ball in cell (3, 3)
    window = (img == COLOURS["window"]).all(-1)
    rows, cols = np.nonzero(window)
    assert (rows.min(), rows.max(), cols.min(), cols.max()) == (20, 49, 20, 49)  # cells 2..4 of both axes


def test_dmlab_episodes_are_first_person_videos(tmp_path):
    from osfd_torchrl.envs.dmlab import HeadlessGLError

    try:
        from osfd_torchrl.envs import make_env

        env = make_env("dmlab:nav_maze_static", seed=0, max_steps=6)
    except (ImportError, HeadlessGLError) as err:
        pytest.skip(f"MiniWorld cannot render here: {err}")
    from tensordict.nn import TensorDictSequential
    from torchrl.modules import QValueModule

    from osfd_torchrl import make_model
    from osfd_torchrl.training.evaluate import evaluate
    from osfd_torchrl.training.video import EpisodeRecorder

    spec = env.action_spec
    net = make_model("osfd", env.observation_spec["observation"].shape, spec.shape[-1], backbone="image",
                     hidden_sizes=(32,))
    policy = TensorDictSequential(net, QValueModule(spec=spec))
    with EpisodeRecorder(env, policy, tmp_path) as rec:
        result = evaluate(env, policy, 1, 6, recorder=rec)
    assert rec.rates.labels == ["lif0", "lif1", "lif2", "lif3"]  # three conv layers and the hidden FC layer
    (video,) = result["videos"]
    frames = decode(tmp_path / video["file"])
    assert frames.shape == (7, video["height"], video["width"], 3) and len({f.tobytes() for f in frames}) == 7
    view = frames[:, :64 * 4]  # the 64x64 first-person picture, scaled up 4x above the overlay
    assert view.shape[1] == 256 and np.abs(np.diff(view.astype(int), axis=0)).sum() > 0


def test_an_env_without_frames_is_named():
    from osfd_torchrl.envs import make_env
    from osfd_torchrl.training.video import VideoUnavailable, frame_source

    with pytest.raises(VideoUnavailable, match="no frames for CartPoleEnv: videos cover the maze, Pac-Man and dmlab"):
        frame_source(make_env("CartPole-v1"))
    with pytest.raises(ConfigError, match="eval.video=true: false for env.kind=gym"):
        from osfd_torchrl.training.validate import validate_config

        validate_config(cfg_of("env=cartpole", "eval.video=true"))


# ------------------------------------------------------------------ figures and the report
def test_training_writes_its_evaluation_videos_and_the_report_embeds_one_gif_per_cell(runs, tmp_path):
    from osfd_torchrl.report import write_report

    saved = json.loads((runs["maze"] / "eval.json").read_text())
    videos = sorted((runs["maze"] / "videos").glob("episode_*.gif"))
    assert [v.name for v in videos] == ["episode_000.gif", "episode_001.gif"]
    assert [v["file"] for v in saved["videos"]] == ["videos/episode_000.gif", "videos/episode_001.gif"]
    assert decode(videos[0]).shape[0] == saved["lengths"][0] + 1
    report = write_report(runs["maze"], tmp_path / "out").read_text()
    assert "## Episodes" in report
    line = next(ln for ln in report.splitlines() if ln.startswith("| maze-u_shape r=1 | dqn-osfd |") and "![" in ln)
    assert "`videos/episode_000.gif`" in line and "](videos/maze-u_shape_r=1__dqn-osfd.gif)" in line
    assert (decode(tmp_path / "out" / "videos" / "maze-u_shape_r=1__dqn-osfd.gif") == decode(videos[0])).all()


def test_the_learning_curve_names_both_of_its_lines(runs, monkeypatch, tmp_path):
    import matplotlib.pyplot as plt

    from osfd_torchrl.training.metrics import plot_learning_curve

    figures = []
    close = plt.close
    monkeypatch.setattr(plt, "close", lambda fig=None: (figures.append(fig), close(fig)))
    plot_learning_curve(runs["maze"] / "metrics.csv", tmp_path / "curve.png", "title")
    legend = figures[0].axes[0].get_legend()
    assert [t.get_text() for t in legend.get_texts()] == [
        "episode return (mean over the log window; left axis)", "success rate (right axis)"]


def test_a_panel_of_more_than_four_curves_splits_methods_from_ablations():
    from osfd_torchrl.report.collect import Run
    from osfd_torchrl.report.plots import curve_panels

    def group(family, **model):
        return [Run(Path("."), {"algo": {"name": "dqn"}, "model": {"family": family, **model}, "env": {}}, [], None)]

    few = {"dqn-ann": group("ann"), "dqn-osfd": group("osfd"), "dqn-osfd_fixed (tau=0.5)": group("osfd_fixed")}
    assert curve_panels(few, "maze") == [("maze", few, set())]
    many = {**few, "dqn-drqn": group("drqn"), "dqn-snn (T=4)": group("snn"),
            "dqn-osfd_fixed (tau=0.1)": group("osfd_fixed"), "dqn-qann": group("qann")}
    (t1, methods, r1), (t2, ablations, refs) = curve_panels(many, "maze")
    assert (t1, t2) == ("maze: methods", "maze: ablations") and r1 == set() and refs == {"dqn-osfd"}
    assert sorted(methods) == ["dqn-ann", "dqn-drqn", "dqn-osfd", "dqn-snn (T=4)"]
    assert sorted(ablations) == ["dqn-osfd", "dqn-osfd_fixed (tau=0.1)", "dqn-osfd_fixed (tau=0.5)", "dqn-qann"]


def test_importing_the_package_stays_light_and_exports_the_loaders_lazily():
    code = ("import sys, osfd_torchrl; heavy = {m.split('.')[0] for m in sys.modules} & {'imageio', 'matplotlib', "
            "'PIL', 'gymnasium', 'gymnasium_robotics', 'miniworld', 'hydra'}; print(sorted(heavy)); "
            "print(osfd_torchrl.load_policy.__module__, osfd_torchrl.load_env.__module__)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=True).stdout
    assert out.split("\n")[:2] == ["[]", "osfd_torchrl.training.load osfd_torchrl.training.load"]
