"""The reproduction study's driver (study/reproduce.py): every sweep composes, a sweep expands into
named runs as Hydra's sweeper would, a study finished in parts runs only what is not committed, and a
driver killed mid-run loses nothing (the run resumes from its checkpoint; committed runs stay as they are)."""

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml
from test_report import make_run

from osfd_torchrl.report.collect import find_runs
from osfd_torchrl.training.config import compose_config
from osfd_torchrl.training.faults import ENV
from osfd_torchrl.training.metrics import read_metrics

pytestmark = pytest.mark.e2e

ROOT = Path(__file__).parents[1]
sys.path.insert(0, str(ROOT / "study"))
import paper  # noqa: E402
import reproduce  # noqa: E402


def study_cfg(*overrides: str):
    """A training config with the study's sweep configs on the search path (as its runs are started)."""
    return compose_config(*overrides, search_path=[ROOT / "study" / "conf"])


@pytest.mark.parametrize("name", reproduce.SWEEPS)
def test_every_sweep_composes_with_its_first_run(name):
    first = reproduce.plan([name])[0]
    cfg = study_cfg(f"+reproduce={name}", *first.overrides)
    assert cfg.eval.episodes >= 10 and cfg.eval.interval > 0 and cfg.checkpoint.interval > 0
    assert reproduce.sweep_params(name)["seed"] == "range(5)"  # at least 5 seeds per cell
    if cfg.algo.name == "ppo":
        assert cfg.total_frames >= (100_000 if cfg.env.kind != "dmlab" else 20_000)
    else:
        assert cfg.total_frames >= 50_000 and cfg.algo.eps_decay_frames < cfg.total_frames
        assert cfg.model.backbone == "auto" and cfg.env.backbone == "grid"  # the paper's grid net


@pytest.mark.parametrize("name", [n for n in reproduce.SWEEPS if "algo" in reproduce.sweep_params(n)])
def test_a_sweep_config_alone_trains_the_algorithm_its_runs_name(name):
    # `+reproduce=dmlab_ppo env=...` without `algo=ppo` must not fall back to the default DQN
    assert study_cfg(f"+reproduce={name}").algo.name == reproduce.sweep_params(name)["algo"]


def test_a_sweep_expands_into_named_runs_seed_by_seed():
    runs = reproduce.plan(["maze_tau"], more_seeds=None)  # the sweep's own seeds
    assert len(runs) == 3 * 3 * 5 and len({r.name for r in runs}) == len(runs)
    assert [r.seed for r in runs[:9]] == [0] * 9  # every cell's first seed before any second one
    assert runs[0].name == "env=u_shape,model.tau=0.1,model=osfd_fixed,seed=0"  # Hydra's override_dirname
    assert runs[0].command == ("python -m osfd_torchrl.train hydra.searchpath=[file://study/conf] +reproduce=maze_tau "
                               "env=u_shape model=osfd_fixed model.tau=0.1 seed=0")
    assert runs[0].legacy_command == ("python -m osfd_torchrl.train +reproduce=maze_tau env=u_shape model=osfd_fixed "
                                      "model.tau=0.1 seed=0")  # what runs committed before study/ record
    assert len(reproduce.plan(["maze_tau"], seeds=2)) == 18
    both = reproduce.plan(["pacman_tau", "maze_tau"], more_seeds=None)
    assert {r.sweep for r in both[:15]} == {"pacman_tau"} and [r.seed for r in both[15:24]] == [0] * 9


def test_where_picks_cells_and_a_bad_filter_names_what_there_is():
    runs = reproduce.plan(["maze_dqn"], more_seeds=None)
    chosen = reproduce.select(runs, "env=s_shape,model=osfd")
    assert [r.seed for r in chosen] == [0, 1, 2, 3, 4] and reproduce.select(runs, "") == runs
    with pytest.raises(SystemExit, match="matches no planned run .*env=s_shape"):
        reproduce.select(runs, "env=s_shap")
    with pytest.raises(SystemExit, match="is not key=value"):
        reproduce.select(runs, "s_shape")


def test_listed_cells_get_their_extra_seeds_after_every_sweeps_own(tmp_path):
    more = tmp_path / "more.yaml"
    cells = {"maze_tau": ["env=spiral,model.tau=0.5,model=osfd_fixed", "env=u_shape,model.tau=0.1,model=osfd_fixed"],
             "pacman_tau": ["env=mediumClassic,model.tau=0.9,model=osfd_fixed"]}
    more.write_text(yaml.safe_dump({"seeds": 7, "cells": cells}))
    runs = reproduce.plan(["maze_tau", "pacman_tau"], more_seeds=more)
    own, extra = runs[:60], runs[60:]
    assert [r.seed for r in own] == [r.seed for r in reproduce.plan(["maze_tau", "pacman_tau"], more_seeds=None)]
    assert [(r.seed, r.sweep) for r in extra] == [(s, w) for s in (5, 6) for w in ("maze_tau",) * 2 + ("pacman_tau",)]
    assert extra[0].command == ("python -m osfd_torchrl.train hydra.searchpath=[file://study/conf] +reproduce=maze_tau "
                                "env=u_shape model=osfd_fixed model.tau=0.1 seed=5")  # as a sweep of range(7) names it
    assert len(reproduce.plan(["maze_tau"], seeds=2, more_seeds=more)) == 18  # --seeds: exactly that many
    text = reproduce.progress_markdown(runs, tmp_path)
    assert "| maze_tau | env=spiral,model.tau=0.5,model=osfd_fixed | 0/7 | - | *not run* |" in text
    assert "| maze_tau | env=s_shape,model.tau=0.5,model=osfd_fixed | 0/5 | - | *not run* |" in text


@pytest.mark.parametrize("content, message", [
    ({"seeds": 10, "cells": {"maze_tau": ["env=spiral,model=osfd_fixed"]}},
     "maze_tau has no cell 'env=spiral,model=osfd_fixed' .its cells: env=s_shape,model.tau=0.1"),
    ({"seeds": 10, "cells": {"maze_taux": []}}, "unknown sweeps maze_taux .valid sweeps: maze_dqn"),
    ({"seeds": "ten", "cells": {}}, "seeds must be a whole number >= 1, got 'ten'"),
    ({"seed": 10, "cells": {}}, "expected the keys seeds and cells, got .'cells', 'seed'."),
    ({"seeds": 10, "cells": {"maze_tau": "env=spiral"}}, "cells must map a sweep to a list of cell names")])
def test_a_bad_more_seeds_file_is_refused_naming_what_was_wrong(content, message, tmp_path):
    more = tmp_path / "more.yaml"
    more.write_text(yaml.safe_dump(content))
    with pytest.raises(SystemExit, match=message):
        reproduce.plan(["maze_tau"], more_seeds=more)


def test_the_committed_more_seeds_file_names_cells_the_sweeps_have():
    runs = reproduce.plan(list(reproduce.SWEEPS))
    extra = runs[len(reproduce.plan(list(reproduce.SWEEPS), more_seeds=None)):]
    assert len(extra) == 29 * 5 and {r.seed for r in extra} == {5, 6, 7, 8, 9}


def test_an_unknown_sweep_is_named_with_the_valid_ones():
    with pytest.raises(SystemExit, match="valid sweeps: maze_dqn"):
        reproduce.plan(["maze_dqm"])


@pytest.mark.parametrize("argv, message", [(["--jobs", "0"], "--jobs must be >= 1"),
                                           (["--max-hours", "-1"], "--max-hours must be > 0"),
                                           (["--seeds", "0"], "--seeds must be >= 1")])
def test_bad_driver_options_are_refused_with_what_is_allowed(argv, message, tmp_path):
    with pytest.raises(SystemExit, match=message):
        reproduce.main([*argv, "--runs", str(tmp_path / "runs"), "--work", str(tmp_path / "w")])


def _nested(flat: dict) -> dict:
    out: dict = {}
    for key, value in flat.items():
        *parents, leaf = key.split(".")
        node = out
        for p in parents:
            node = node.setdefault(p, {})
        node[leaf] = value
    return out


def _plant(runs_dir: Path, run, command: str | None = None, **changed) -> Path:
    path = runs_dir / run.sweep / run.name
    path.mkdir(parents=True)
    config = {**reproduce.sweep_settings(run.sweep), **changed, "seed": run.seed}
    (path / "config.yaml").write_text(yaml.safe_dump(_nested(config)))
    (path / "eval.json").write_text('{"mean": 1.0}')
    (path / "run.json").write_text(json.dumps({"command": command or run.command}))
    return path


def test_a_committed_run_is_done_only_if_its_command_is_the_planned_one(tmp_path, capsys):
    a, b = reproduce.plan(["smoke"])
    _plant(tmp_path, a)
    _plant(tmp_path, b, command=b.command + " total_frames=10")
    assert reproduce.is_done(a, tmp_path) and not reproduce.is_done(b, tmp_path)
    assert "total_frames=10" in capsys.readouterr().out  # named, not silently re-run over
    text = reproduce.progress_markdown([a, b], tmp_path)
    capsys.readouterr()
    shutil.rmtree(tmp_path / b.sweep / b.name)
    _plant(tmp_path, b, **{"total_frames": 100})  # the sweep file's budget changed since this run
    assert not reproduce.is_done(b, tmp_path)
    assert "total_frames: committed 100, the sweep file 320" in capsys.readouterr().out
    assert "| smoke | env=u_shape,model=ann | 1/2 | 0 | *incomplete* |" in text


def test_a_run_committed_before_the_study_had_its_folder_is_still_done(tmp_path):
    a, _ = reproduce.plan(["smoke"])
    _plant(tmp_path, a, command=a.legacy_command)  # recorded without hydra.searchpath=[file://study/conf]
    assert reproduce.is_done(a, tmp_path)


def test_progress_estimates_the_hours_left_from_finished_runs_of_the_same_kind(tmp_path):
    smoke = reproduce.plan(["smoke"])  # two maze ann DQN runs
    tau = reproduce.plan(["maze_tau"], seeds=1)  # nine osfd_fixed runs: no finished run of that model
    (_plant(tmp_path, smoke[0]) / "eval.json").write_text('{"wall_time": 7200.0}')
    text = reproduce.progress_markdown(smoke + tau, tmp_path, jobs=2)
    assert "| smoke | 2 | 1 | 1 | 1.0 | 0 |" in text  # one run left, costed like the finished one, 2 at a time
    assert "| maze_tau | 9 | 0 | 9 | 0.0 | 9 |" in text  # no estimate rather than a guess
    assert "| all | 11 | 1 | 10 | 1.0 | 9 |" in text


def test_publishing_copies_only_the_small_files_and_keeps_an_older_copy(tmp_path):
    work = tmp_path / "work"
    work.mkdir()
    for f in (*reproduce.KEEP, "checkpoint.pt", "membranes.pt"):
        (work / f).write_text(f)
    target = tmp_path / "runs" / "s" / "r"
    target.mkdir(parents=True)
    (target / "eval.json").write_text("old")
    reproduce.publish(work, target)
    assert sorted(p.name for p in target.iterdir()) == sorted(reproduce.KEEP)
    (older,) = target.parent.glob(".r.replaced-*")  # hidden: kept, but no run of the report
    assert (older / "eval.json").read_text() == "old"


def test_a_replaced_run_is_kept_but_reported_once(tmp_path):
    runs = tmp_path / "runs" / "maze_dqn"
    make_run(runs, "env=u_shape,model=osfd,seed=0", ret=0.2)
    make_run(tmp_path / "work", "new", ret=0.9)
    reproduce.publish(tmp_path / "work" / "new", runs / "env=u_shape,model=osfd,seed=0")
    (run,) = find_runs(tmp_path / "runs")  # the older copy would be a second seed 0 of the cell
    assert run.eval["mean"] == 0.9 and len(list(runs.glob(".*replaced-*"))) == 1


def test_a_run_killed_before_its_first_checkpoint_is_set_aside_not_deleted(tmp_path):
    run = reproduce.plan(["smoke"])[0]
    work = tmp_path / run.name
    work.mkdir()
    (work / "metrics.csv").write_text("frames\n")
    cmd = reproduce.train_command(run, work, None)
    assert f"hydra.run.dir='{work}'" in cmd and "+reproduce=smoke" in cmd
    (aside,) = tmp_path.glob(f"{run.name}.killed-*")
    assert (aside / "metrics.csv").exists() and not work.exists()
    (work / "x").mkdir(parents=True)
    (work / "checkpoint.pt").write_text("")
    assert reproduce.train_command(run, work, None)[-1] == f"resume='{work}'"
    slurm = reproduce.train_command(run, work, "slurm")  # a resume goes through the launcher too
    assert slurm[3:5] == ["-m", "hydra/launcher=slurm"] and slurm[-1] == f"resume='{work}'"
    assert f"hydra.sweep.subdir='{run.name}'" in slurm


def _driver(tmp_path: Path, pause: str | None = None) -> subprocess.Popen:
    env = {k: v for k, v in os.environ.items() if k != ENV}
    env["OMP_NUM_THREADS"] = "1"
    if pause:
        env[ENV] = pause
    args = ["--only", "smoke", "--jobs", "1", "--runs", str(tmp_path / "runs"), "--work", str(tmp_path / "work"),
            "--out", str(tmp_path / "out"), "--random-episodes", "3"]
    return subprocess.Popen([sys.executable, str(ROOT / "study" / "reproduce.py"), *args], cwd=ROOT, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, start_new_session=True)


def test_a_study_killed_mid_run_resumes_that_run_and_reruns_nothing_committed(tmp_path):
    first, second = reproduce.plan(["smoke"])
    log = tmp_path / "work" / "smoke" / f"{first.name}.log"
    proc = _driver(tmp_path, pause="collection@300")  # the first run parks after its checkpoint at 224 frames
    deadline = time.time() + 240
    while not (log.exists() and "osfd: paused at collection" in log.read_text()):
        assert proc.poll() is None and time.time() < deadline, proc.stdout.read() if proc.poll() is not None else ""
        time.sleep(0.5)
    os.killpg(proc.pid, signal.SIGKILL)  # the driver and its training, as a machine going down would
    proc.wait()
    proc.stdout.close()
    assert not (tmp_path / "runs" / "smoke" / first.name).exists()  # nothing half-published

    proc = _driver(tmp_path)
    out, _ = proc.communicate(timeout=300)
    assert proc.returncode == 0, out
    assert "0 of 2 runs done; 2 to run" in out
    committed = tmp_path / "runs" / "smoke"
    for run in (first, second):
        files = sorted(p.name for p in (committed / run.name).iterdir())
        assert files == sorted(reproduce.KEEP), files
        assert json.loads((committed / run.name / "run.json").read_text())["command"] == run.command
    resumed = [int(float(r["frames"])) for r in read_metrics(committed / first.name / "metrics.csv")]
    assert len(resumed) == len(set(resumed)) and resumed[-1] >= 320  # the resumed run's rows, each once
    curve = [int(float(r["frames"])) for r in read_metrics(committed / first.name / "eval_curve.csv")]
    assert curve[0] == 0 and len(curve) == len(set(curve))
    assert "resume:" in (tmp_path / "work" / "smoke" / f"{first.name}.log").read_text()
    progress = (tmp_path / "out" / "progress.md").read_text()
    assert "| maze_dqn | env=u_shape,model=drqn | 0/5 | - | *not run* |" in progress  # the study's plan, not smoke's
    stamp = (committed / first.name / "eval.json").stat().st_mtime_ns

    proc = _driver(tmp_path)
    out, _ = proc.communicate(timeout=300)
    assert proc.returncode == 0 and "2 of 2 runs done; 0 to run" in out, out
    assert (committed / first.name / "eval.json").stat().st_mtime_ns == stamp  # not re-run
    assert (tmp_path / "out" / "comparison.md").exists() and list((tmp_path / "runs" / "random").glob("*.json"))


def test_a_hydra_launcher_runs_each_missing_run_as_a_one_job_multirun(tmp_path):
    """What ``--launcher submitit_slurm`` does on a cluster, with submitit's local executor here."""
    reproduce.main(["--only", "smoke", "--seeds", "1", "--launcher", "submitit_local", "--runs", str(tmp_path / "runs"),
                    "--work", str(tmp_path / "work"), "--out", str(tmp_path / "out"), "--random-episodes", "2"])
    (run,) = reproduce.plan(["smoke"], seeds=1)
    assert sorted(p.name for p in (tmp_path / "runs" / "smoke" / run.name).iterdir()) == sorted(reproduce.KEEP)
    assert (tmp_path / "work" / "smoke" / run.name / "checkpoint.pt").exists()  # the job trained in its work dir


def test_a_study_without_runs_or_out_publishes_into_its_editions_folders(tmp_path, monkeypatch):
    """The edition's own folders are the defaults (``python study/reproduce.py --edition 3`` names neither)."""
    own = reproduce.Edition(("smoke",), tmp_path / "edition" / "runs", tmp_path / "edition", None, one_code=False)
    monkeypatch.setattr(reproduce, "edition", lambda number: own)
    reproduce.main(["--only", "smoke", "--seeds", "1", "--work", str(tmp_path / "work"), "--random-episodes", "2"])
    (run,) = reproduce.plan(["smoke"], seeds=1)
    assert sorted(p.name for p in (own.runs / "smoke" / run.name).iterdir()) == sorted(reproduce.KEEP)
    assert (own.out / "progress.md").exists()


def test_a_work_dir_of_another_training_code_is_set_aside_and_started_over_not_resumed(tmp_path, capsys):
    # a finished run of the old code, resumed, would only evaluate its old network again and be published
    run = reproduce.plan(["smoke"])[0]
    work = tmp_path / run.name
    work.mkdir()
    (work / "checkpoint.pt").write_text("")
    (work / "run.json").write_text(json.dumps({"training_code": "sha256:aaaaaaaaaaaaaaaa"}))
    assert reproduce.train_command(run, work, None, "sha256:aaaaaaaaaaaaaaaa")[-1] == f"resume='{work}'"
    cmd = reproduce.train_command(run, work, None, "sha256:bbbbbbbbbbbbbbbb")
    assert f"hydra.run.dir='{work}'" in cmd and not any(a.startswith("resume=") for a in cmd)
    (aside,) = tmp_path.glob(f"{run.name}.other-code-*")
    assert (aside / "checkpoint.pt").exists() and not work.exists()
    assert "made by training code sha256:aaaaaaaaaaaaaaaa, not sha256:bbbbbbbbbbbbbbbb" in capsys.readouterr().out


def test_progress_counts_only_this_codes_runs_and_names_the_copies_set_aside(tmp_path):
    a, b = reproduce.plan(["smoke"])
    for run, code in ((a, "sha256:bbbbbbbbbbbbbbbb"), (b, "sha256:aaaaaaaaaaaaaaaa")):
        path = _plant(tmp_path, run)
        (path / "run.json").write_text(json.dumps({"command": run.command, "training_code": code}))
    old = tmp_path / a.sweep / f".{a.name}.replaced-20261225-043433"
    shutil.copytree(tmp_path / b.sweep / b.name, old)  # a copy of the old code's, set aside
    text = reproduce.progress_markdown([a, b], tmp_path, code="sha256:bbbbbbbbbbbbbbbb")
    assert "1 of 2 planned runs finished" in text  # b, of the other code, is not this edition's
    assert "| smoke | 1 | sha256:aaaaaaaaaaaaaaaa | 1 | 0 |" in text.split("## Runs set aside")[1]  # b's files
    for path in (old, tmp_path / a.sweep / a.name):
        (path / "eval.json").write_text(json.dumps({"mean": 0.5, "wall_time": len(str(path))}))
        (path / "eval_curve.csv").write_text(f"frames,mean,wall_time\n5000,0.5,{len(str(path))}\n")
        (path / "metrics.csv").write_text("frames,loss\n5000,0.1\n")
    text = reproduce.progress_markdown([a, b], tmp_path, code="sha256:bbbbbbbbbbbbbbbb")
    assert "| smoke | 1 | sha256:aaaaaaaaaaaaaaaa | 1 | 1 |" in text  # made again: the same but its wall time
    (old / "metrics.csv").write_text("frames,loss\n5000,0.2\n")
    assert "| 1 | 0 |" in reproduce.progress_markdown([a, b], tmp_path)
    shutil.rmtree(old)
    assert "Runs set aside" not in reproduce.progress_markdown([a, b], tmp_path)


_PLAN = {"sweeps": ["smoke", "maze_tau", "maze_radius"], "cut_order": ["maze_radius", "maze_tau"]}


@pytest.mark.parametrize("content, message", [
    ("- sweep: maze_tau\n  decided: 2026-12-25\n  why: dear\n",
     r"cuts \['maze_tau'\]: the plan cuts whole sweeps in its cut_order \['maze_radius', 'maze_tau'\]"),
    ("- sweep: maze_tau\n  decided: 2026-12-25\n  why: dear\n- sweep: maze_radius\n  decided: 2026-12-25\n"
     "  why: dear\n", r"must be its first 2 in that order"),
    ("- sweep: maze_radius\n  decided: 2026-12-25\n", r"cut 1 must have exactly sweep, decided and why"),
    ("- sweep: maze_radius\n  decided: 2026-12-25\n  why: ''\n", r"each a non-empty string"),
    ("sweep: maze_radius\n", r"a list of cuts \(sweep, decided, why\), got dict"),
])
def test_a_cut_out_of_the_plans_order_or_without_its_reason_is_refused(content, message, tmp_path):
    path = tmp_path / "cuts.yaml"
    path.write_text(content)
    with pytest.raises(SystemExit, match=message):
        reproduce.load_cuts(_PLAN, path, tmp_path / "runs")


def test_a_sweep_with_finished_runs_cannot_be_cut(tmp_path):
    path = tmp_path / "cuts.yaml"
    path.write_text("- sweep: maze_radius\n  decided: 2026-12-25\n  why: dear\n")
    assert reproduce.load_cuts(_PLAN, path, tmp_path / "runs")[0].why == "dear"
    _plant(tmp_path / "runs", reproduce.plan(["maze_radius"], more_seeds=None)[0])
    with pytest.raises(SystemExit, match=r"cuts maze_radius, which has 1 finished runs .* a sweep is cut before"):
        reproduce.load_cuts(_PLAN, path, tmp_path / "runs")
    assert reproduce.load_cuts(_PLAN, tmp_path / "none.yaml", tmp_path / "runs") == ()  # no file: no cuts


def test_progress_and_the_comparison_state_each_cut_with_the_cells_it_removed(tmp_path):
    cut = (reproduce.Cut("maze_radius", "2026-12-25", "too dear"),)
    smoke = reproduce.plan(["smoke"])
    _plant(tmp_path / "runs", smoke[0])
    text = reproduce.progress_markdown(smoke, tmp_path / "runs", cuts=cut)
    assert "1 of 2 planned runs finished" in text  # the cut sweep's runs are not planned any more
    section = text.split("## Cut from the plan")[1]
    cells = sorted({r.cell for r in reproduce.plan(["maze_radius"], more_seeds=None)})
    assert "**maze_radius** (decided 2026-12-25): " in section and "Why: too dear" in section
    assert all(f"`{c}`" in section for c in cells)
    assert "maze_radius" not in text.split("## Cut from the plan")[0]
    for seed in range(2):
        make_run(tmp_path / "c", f"osfd{seed}", seed=seed, ret=0.9)
        make_run(tmp_path / "c", f"ann{seed}", family="ann", seed=seed, ret=0.8)
    comparison = paper.write_comparison(tmp_path / "c", tmp_path / "out", cut=reproduce.cuts_markdown(cut)).read_text()
    assert comparison.index("## Cut from the plan") < comparison.index("## The paper's orderings, tested")
    assert "Why: too dear" in comparison


def test_the_third_edition_runs_the_plan_less_its_committed_cuts():
    ed = reproduce.edition(3)
    planned = yaml.safe_load(reproduce.PLAN.read_text())
    assert [c.sweep for c in ed.cuts] == planned["cut_order"][:len(ed.cuts)]
    assert list(ed.sweeps) == [s for s in planned["sweeps"] if s not in {c.sweep for c in ed.cuts}]


def test_a_cut_sweep_cannot_be_run_by_name(tmp_path):
    with pytest.raises(SystemExit, match=r"--only ed3_radius: cut from the plan for cost .* this edition runs ed3_"):
        reproduce.main(["--edition", "3", "--only", "ed3_radius", "--runs", str(tmp_path), "--out", str(tmp_path)])


def test_an_unfinished_editions_comparison_says_its_verdicts_are_interim(tmp_path):
    a, b = reproduce.plan(["smoke"])
    _plant(tmp_path / "runs", a)
    status = reproduce.plan_status([a, b], tmp_path / "runs")
    assert status.startswith("**Interim: 1 of 2 planned runs are in**")
    for seed in range(2):
        make_run(tmp_path / "c", f"osfd{seed}", seed=seed, ret=0.9)
        make_run(tmp_path / "c", f"ann{seed}", family="ann", seed=seed, ret=0.8)
    lines = paper.write_comparison(tmp_path / "c", tmp_path / "out", status=status).read_text().splitlines()
    assert lines[0] == "# Reproduction: our runs beside the paper" and lines[2] == status  # before any verdict
    _plant(tmp_path / "runs", b)
    assert reproduce.plan_status([a, b], tmp_path / "runs") == ""  # complete: nothing to warn of
    assert "Interim" not in paper.write_comparison(tmp_path / "c", tmp_path / "out").read_text()
