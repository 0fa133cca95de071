"""Sample efficiency (AUC, frames and seconds to a threshold), the random baseline and the radius and noise
claims, on small planted run directories."""

import json
import sys
from pathlib import Path

import pytest
from test_report import make_run

sys.path.insert(0, str(Path(__file__).parents[1] / "study"))
from paper import comparison_markdown, write_comparison  # noqa: E402

from osfd_torchrl.report import ReportError, load_run, scan_runs, write_report
from osfd_torchrl.report.collect import find_random, find_runs, load_random
from osfd_torchrl.report.efficiency import auc, late_training, pacman_threshold, reaches, thresholds

PACMAN = {"kind": "pacman", "layout": "mediumClassic", "label": "pacman-mediumClassic", "noise": 0.0}


def row_of(text, *needles):
    return next(line for line in text.splitlines() if all(n in line for n in needles))


def maze_curve(success, step=1000, wall=10.0):
    """Curve points with the given success rates (return = success rate), one every ``step`` frames."""
    return [(i * step, i * wall, s, s) for i, s in enumerate(success)]


def test_auc_is_the_trapezoidal_mean_over_the_frame_span(tmp_path):
    curve = [(0, 0, 0.0, None), (10, 1, 1.0, None), (30, 3, 1.0, None)]
    run = load_run(make_run(tmp_path, "r", ret=1.0, curve=curve))
    assert [row["frames"] for row in run.curve] == [0, 10, 30] and "success_rate" not in run.curve[0]
    assert auc(run.curve) == pytest.approx((0.5 * 10 + 1.0 * 20) / 30)
    assert auc(run.curve[:1]) is None and auc(run.curve, "success_rate") is None
    assert load_run(make_run(tmp_path, "old", ret=1.0)).curve == []  # first-edition runs have none


def test_frames_to_threshold_counts_a_censored_run_at_its_budget(tmp_path):
    make_run(tmp_path, "osfd0", seed=0, ret=1.0, curve=maze_curve([0, 0.5, 0.95, 1.0]))  # reaches 0.9 at 2000
    make_run(tmp_path, "osfd1", seed=1, ret=0.4, curve=maze_curve([0, 0.2, 0.3, 0.5]))  # never: 3000, a bound
    runs = find_runs(tmp_path)
    ths = thresholds(runs)
    assert ths["maze-u_shape r=1"].value == 0.9
    got = reaches(runs, ths)[("maze-u_shape r=1", "dqn-osfd")]
    assert [(x.frames, x.wall_time, x.reached) for x in got] == [(2000, 20, True), (3000, 30, False)]
    report = write_report(tmp_path, tmp_path / "out").read_text()
    row = row_of(report, "| maze-u_shape r=1 | dqn-osfd | 2 |")
    assert "| 2500 ± 500 (lower bound) | 25 ± 5 (lower bound) | 1/2 |" in row
    assert "success rate ≥ 0.9" in report and (tmp_path / "out" / "eval_curves.png").exists()
    assert (tmp_path / "out" / "eval_success_curves.png").exists()
    text = comparison_markdown(runs)
    assert "## Frames to threshold" in text and "1/2" in row_of(text, "| maze-u_shape r=1 | dqn-osfd |", "lower")


def test_a_threshold_touched_once_is_not_reached(tmp_path):
    make_run(tmp_path, "osfd0", seed=0, ret=0.0, curve=maze_curve([0, 1.0, 0.0, 1.0, 0.0]))  # swings: never held
    make_run(tmp_path, "osfd1", seed=1, ret=1.0, curve=maze_curve([0, 1.0, 0.0, 1.0, 1.0]))  # held from 3000
    runs = find_runs(tmp_path)
    got = reaches(runs, thresholds(runs))[("maze-u_shape r=1", "dqn-osfd")]
    assert [(x.frames, x.reached) for x in got] == [(4000, False), (3000, True)]


def test_the_pacman_threshold_is_midway_between_the_ann_dqns_first_and_last_curve_points(tmp_path):
    for seed, (start, final) in enumerate([(-400, 100), (-300, 200)]):
        make_run(tmp_path, f"ann{seed}", family="ann", seed=seed, ret=final, env=PACMAN,
                 curve=[(0, 0, start, None), (1000, 5, final, None)])
    make_run(tmp_path, "osfd0", ret=0.0, env=PACMAN, curve=[(0, 0, -450, None), (500, 2, -120, None),
                                                            (1000, 4, -90, None), (1500, 6, -80, None)])
    runs = find_runs(tmp_path)
    th = thresholds(runs)["pacman-mediumClassic r=1"]
    assert th.column == "mean" and th.value == pytest.approx(-100)  # (mean(-400, -300) + mean(100, 200)) / 2
    assert "midway" in th.how and "2 ANN DQN seeds" in th.how
    osfd = reaches(runs, {"pacman-mediumClassic r=1": th})[("pacman-mediumClassic r=1", "dqn-osfd")]
    assert [(x.frames, x.reached) for x in osfd] == [(1000, True)]
    ann = [r for r in runs if r.method == "dqn-ann"]
    for r in ann:
        r.curve[-1]["mean"] = -500  # an ANN that did not learn: no threshold rather than one below its start
    assert pacman_threshold(ann).value is None and "not above" in pacman_threshold(ann).how
    assert pacman_threshold([]).value is None


def test_the_table_1_claim_is_judged_as_training_seconds_to_the_threshold(tmp_path):
    s_shape = {"task": "s_shape", "label": "maze-s_shape"}
    for seed in range(4):
        make_run(tmp_path, f"osfd{seed}", seed=seed, ret=1.0, env=s_shape,
                 curve=maze_curve([0, 1, 1], wall=10 + seed))
        make_run(tmp_path, f"ann{seed}", family="ann", seed=seed, ret=1.0, env=s_shape,
                 curve=maze_curve([0, 0, 1, 1], wall=30 + seed))  # reaches at the third point: 60+ s
    text = comparison_markdown(find_runs(tmp_path))
    row = row_of(text, "less wall time than dqn-ann")
    assert row.startswith("| maze-s_shape r=1 |") and row.endswith("| supported |") and "+51.5 [" in row
    assert "| maze-s_shape r=1 | dqn-osfd | 12 ± 1 | 4/4 | 2.4 |" in text
    assert "## Sample efficiency: the paper's orderings judged by AUC" in text


def test_a_censored_osfd_run_leaves_its_lead_unresolved(tmp_path):
    s_shape = {"task": "s_shape", "label": "maze-s_shape"}
    for seed in range(4):  # OSFD's seed 3 never holds the threshold: its 20 s are a lower bound
        make_run(tmp_path, f"osfd{seed}", seed=seed, ret=1.0, env=s_shape,
                 curve=maze_curve([0, 1, 1] if seed < 3 else [0, 0, 0], wall=10))
        make_run(tmp_path, f"ann{seed}", family="ann", seed=seed, ret=1.0, env=s_shape,
                 curve=maze_curve([0, 0, 1, 1], wall=30 + seed))
    row = row_of(comparison_markdown(find_runs(tmp_path)), "less wall time than dqn-ann")
    assert "[+" in row and row.endswith("| not resolved |")  # the interval alone would say supported


def test_seconds_are_compared_only_on_the_seeds_every_method_ran(tmp_path):
    # Seeds 0-3 of both methods ran together; OSFD's extra seeds 4-7 ran later on a far faster machine.
    # Counted, they would make OSFD look faster (supported); they enter neither the seconds nor the verdict.
    s_shape = {"task": "s_shape", "label": "maze-s_shape"}
    for seed in range(8):
        runs = [("osfd", 30 + seed if seed < 4 else 1.0)] + ([("ann", 33 - seed)] if seed < 4 else [])
        for family, wall in runs:
            d = make_run(tmp_path, f"{family}{seed}", family=family, seed=seed, ret=1.0, env=s_shape,
                         curve=maze_curve([0, 0, 1, 1], wall=wall))
            ev = json.loads((d / "eval.json").read_text())
            (d / "eval.json").write_text(json.dumps({**ev, "wall_time": 3 * wall}))
    text = comparison_markdown(find_runs(tmp_path))
    assert row_of(text, "less wall time than dqn-ann").endswith("| not resolved |")
    assert "| maze-s_shape r=1 | dqn-osfd | 63 ± 2 | 4/4 | 2.4 |" in text  # seeds 0-3 only: 60-66 s
    assert "| maze-s_shape r=1 | dqn-osfd | 94 | 1.00 |" in text  # per run, seeds 0-3: 90-99 s against 90-99
    assert "`maze-s_shape r=1` seeds 0, 1, 2, 3" in text


def radius_runs(tmp_path, leads):
    """dqn-osfd and dqn-ann at radius r on maze-s_shape, 4 seeds each: osfd at 0.5 + lead, ann at 0.5."""
    for r, lead in leads.items():
        for seed in range(4):
            jitter = 0.01 * (seed - 1.5)
            env = {"task": "s_shape", "label": "maze-s_shape", "radius": r}
            make_run(tmp_path, f"r{r}/osfd{seed}", seed=seed, ret=0.5 + lead + jitter, env=env)
            make_run(tmp_path, f"r{r}/ann{seed}", family="ann", seed=seed, ret=0.5 - jitter, env=env)


def test_the_radius_claim_is_a_difference_of_differences(tmp_path):
    radius_runs(tmp_path / "clear", {1: 0.4, 2: 0.2, 4: 0.0})
    row = row_of(comparison_markdown(find_runs(tmp_path / "clear")), "lead over dqn-ann: r=1 > r=4")
    assert row.startswith("| maze-s_shape (noise=0) |") and "| final | +0.400 | +0.000 | +0.400 [" in row
    assert row.endswith("| supported |")
    radius_runs(tmp_path / "flat", {1: 0.0, 4: 0.0})
    row = row_of(comparison_markdown(find_runs(tmp_path / "flat")), "lead over dqn-ann: r=1 > r=4")
    assert row.endswith("| not resolved |")


def test_the_noise_claim_compares_each_methods_degradation(tmp_path):
    env = {**PACMAN, "layout": "capsuleClassic", "label": "pacman-capsuleClassic"}
    for noise, (osfd, ann) in {0.1: (-100, -100), 0.5: (-110, -300)}.items():
        for seed in range(3):
            make_run(tmp_path, f"{noise}/osfd{seed}", seed=seed, ret=osfd + seed, env={**env, "noise": noise})
            make_run(tmp_path, f"{noise}/ann{seed}", family="ann", seed=seed, ret=ann - seed,
                     env={**env, "noise": noise})
    text = comparison_markdown(find_runs(tmp_path))
    row = row_of(text, "loses less than dqn-ann from noise 0.1 to 0.5")
    assert row.startswith("| pacman-capsuleClassic (radius=1) |") and "| final | +10.000 | +200.000 |" in row
    assert row.endswith("| supported |") and "Of 1 radius and noise claims with runs: 1 supported" in text


def test_the_final_policy_is_judged_against_the_random_baseline(tmp_path):
    for seed in range(3):
        make_run(tmp_path, f"osfd{seed}", seed=seed, ret=0.9 + 0.01 * seed)
        make_run(tmp_path, f"ann{seed}", family="ann", seed=seed, ret=-0.5 + 0.01 * seed)
    (tmp_path / "random").mkdir()
    (tmp_path / "random" / "u_shape.json").write_text(json.dumps(
        {"env": "maze-u_shape r=1", "policy": "uniform random actions", "episodes": 4,
         "returns": [-0.2, -0.3, -0.1, -0.2], "successes": [0, 0, 0, 0], "seed": 0, "command": "x"}))
    runs, _ = scan_runs(tmp_path)  # the random folder holds no config.yaml: no run
    assert len(runs) == 6
    text = write_comparison(tmp_path, tmp_path / "out").read_text()
    assert row_of(text, "| maze-u_shape r=1 | dqn-osfd | 3 |").endswith("| above random |")
    assert row_of(text, "| maze-u_shape r=1 | dqn-ann | 3 |").endswith("| below random |")
    assert "-0.200 ± 0.071 (4 episodes)" in text


def test_first_edition_runs_without_curves_or_baselines_say_so(tmp_path):
    make_run(tmp_path, "osfd0", ret=0.5)
    make_run(tmp_path, "ann0", family="ann", ret=0.4)
    text = comparison_markdown(find_runs(tmp_path), find_random(tmp_path))
    assert "No curves" in text and "## Frames to threshold" not in text and "## Learning above random" not in text
    assert "## Beyond the tables" not in text
    report = write_report(tmp_path, tmp_path / "out").read_text()
    assert "## Sample efficiency" in report and "No curves" in report
    assert not (tmp_path / "out" / "eval_curves.png").exists()


def test_a_malformed_curve_line_skips_the_run_naming_file_and_line(tmp_path):
    make_run(tmp_path, "good", ret=0.5, curve=maze_curve([0, 1]))
    bad = make_run(tmp_path, "bad", seed=1, ret=0.5)
    (bad / "eval_curve.csv").write_text("frames,wall_time,episodes,mean,std,success_rate\n0,0,5,abc,0,0\n")
    runs, skipped = scan_runs(tmp_path)
    assert [r.path.name for r in runs] == ["good"]
    assert "bad/eval_curve.csv: line 2: not a number: mean='abc'" in skipped[0].reason
    (bad / "eval_curve.csv").write_text("frames,return_mean\n0,1\n")
    with pytest.raises(ReportError, match=r"bad/eval_curve.csv: not an evaluation curve \(no 'wall_time', 'mean'"):
        load_run(bad)


def test_a_malformed_random_baseline_is_named_and_left_out(tmp_path):
    folder = tmp_path / "random"
    folder.mkdir()
    (folder / "broken.json").write_text("{not json")
    (folder / "empty.json").write_text(json.dumps({"env": "maze-u_shape r=1", "returns": []}))
    (folder / "good.json").write_text(json.dumps({"env": "maze-u_shape r=1", "returns": [1, 2]}))
    with pytest.raises(ReportError, match=r"empty.json: 'returns' is not a non-empty list of numbers"):
        load_random(folder / "empty.json")
    with pytest.warns(UserWarning) as caught:
        found = find_random(tmp_path)
    assert [b.path.name for b in found] == ["good.json"] and found[0].returns == [1.0, 2.0]
    assert [str(w.message).split("/")[-1].split(":")[0] for w in caught] == ["broken.json", "empty.json"]
    assert all(str(w.message).startswith("random baseline skipped: ") for w in caught)


def test_the_greedy_final_policy_is_shown_beside_the_last_fifth_of_training(tmp_path):
    # training return/success 0.1 early, then 0.8 and 1.0 in the last fifth (frames >= 8000 of 10000)
    rows = ((2000, 0.1), (7000, 0.1), (8000, 0.8), (10000, 1.0))
    make_run(tmp_path, "drqn0", family="drqn", seed=0, ret=0.2, rows=rows)
    make_run(tmp_path, "drqn1", family="drqn", seed=1, ret=0.4, rows=rows)
    make_run(tmp_path, "drqn2", family="drqn", seed=2, ret=None, rows=rows)  # unfinished: not counted
    runs = find_runs(tmp_path)
    assert late_training(runs[0]) == pytest.approx(0.9) and late_training(runs[0], "success_rate") == 0.9
    text = comparison_markdown(runs)
    row = row_of(text, "| maze-u_shape r=1 | dqn-drqn | 2 |")
    assert row.endswith("| 0.300 ± 0.100 | 0.900 ± 0.000 | 0.300 ± 0.100 | 0.900 ± 0.000 | - |")


def test_the_energy_table_averages_table_1s_setting_only(tmp_path):
    # radius 1 runs at make_run's 0.2 µJ; a radius-3 run (another input size) at 9 µJ is not averaged in
    make_run(tmp_path, "osfd_r1", ret=1.0)
    far = make_run(tmp_path, "osfd_r3", ret=1.0, radius=3)
    ev = json.loads((far / "eval.json").read_text())
    ev["energy"]["energy_pj_per_decision"] = 9e6
    (far / "eval.json").write_text(json.dumps(ev))
    text = comparison_markdown(find_runs(tmp_path))
    assert "| maze | dqn-osfd | 0.2000 |" in row_of(text, "| maze | dqn-osfd |")
