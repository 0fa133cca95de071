"""The report on small synthetic run directories: numbers equal hand-computed ones, bad input is named."""

import json

import numpy as np
import pytest
import yaml

from osfd_torchrl.report import ReportError, find_runs, load_run, scan_runs, write_report
from osfd_torchrl.report.tables import iqm_ci


def make_run(root, name, family="osfd", seed=0, ret=None, tau=None, rows=((1000, 0.5), (2000, 0.8)), radius=1,
             env=None, curve=None):
    """A run directory; ``env`` updates the env config (default maze-u_shape), ``curve`` writes
    ``eval_curve.csv`` from ``(frames, wall_time, mean, success_rate or None)`` points."""
    d = root / name
    d.mkdir(parents=True)
    model = {"family": family, "backbone": "mlp", "hidden_sizes": [8]}
    if tau is not None:
        model["tau"] = tau
    cfg = {"seed": seed, "algo": {"name": "dqn"}, "model": model,
           "env": {"kind": "maze", "task": "u_shape", "label": "maze-u_shape", "radius": radius, **(env or {})}}
    (d / "config.yaml").write_text(yaml.safe_dump(cfg))
    if curve is not None:
        lines = ["frames,wall_time,episodes,mean,std,success_rate"]
        lines += [f"{f},{w},5,{m},0,{'' if s is None else s}" for f, w, m, s in curve]
        (d / "eval_curve.csv").write_text("\n".join(lines) + "\n")
    lines = ["frames,return_mean,success_rate"] + [f"{f},{r},{r}" for f, r in rows]
    (d / "metrics.csv").write_text("\n".join(lines) + "\n")
    if ret is not None:
        energy = {"energy_pj_per_decision": 2e5, "energy_15pct_pj_per_decision": 4e4, "macs_per_decision": 100,
                  "acs_per_decision": 50, "neurons": {"core0.lif0": {"firing_rate": 0.2, "mortality": 0.1}}}
        (d / "eval.json").write_text(json.dumps({"mean": ret, "std": 0.0, "returns": [ret], "success_rate": ret,
                                                 "energy": energy}))
    return d


def test_tables_hold_the_hand_computed_mean_and_std_and_flag_unfinished_runs(tmp_path):
    for seed, ret in enumerate([0.2, 0.4, 0.9]):
        make_run(tmp_path, f"osfd{seed}", seed=seed, ret=ret)
    make_run(tmp_path, "osfd3", seed=3, ret=None)  # still running / crashed: no eval.json
    make_run(tmp_path, "ann0", family="ann", ret=1.0)
    report = write_report(tmp_path, tmp_path / "out").read_text()
    mean, std = np.mean([0.2, 0.4, 0.9]), np.std([0.2, 0.4, 0.9])
    assert f"| maze-u_shape r=1 | dqn-osfd | {mean:.3f} ± {std:.3f} [3/4 finished] |" in report
    assert "| maze-u_shape r=1 | dqn-ann | 1.000 ± 0.000 |" in report
    assert "not finished (running or crashed)" in report and "osfd3" in report
    assert "| 0.2000 | 0.0400 | 100 | 50 | 20.0% | 10.0% |" in report  # energy in µJ, firing, mortality
    assert (tmp_path / "out" / "learning_curves.png").stat().st_size > 0


def test_iqm_matches_the_definition_and_its_interval_contains_it():
    values = [0.0, 1.0, 2.0, 3.0, 4.0, 100.0, 5.0, 6.0]
    iqm, lo, hi = iqm_ci(values)
    q = np.sort(values)[2:6]  # the middle 50% of 8 values
    assert iqm == pytest.approx(q.mean())
    assert lo <= iqm <= hi


def test_tau_ablation_and_radius_sweep_appear_when_the_sweep_has_them(tmp_path):
    for tau, ret in [(0.1, 0.3), (0.5, 0.6), (0.9, 0.5)]:
        make_run(tmp_path, f"fixed{tau}", family="osfd_fixed", tau=tau, ret=ret)
    make_run(tmp_path, "adaptive", ret=0.7)
    make_run(tmp_path, "adaptive_r2", ret=0.9, radius=2, seed=1)
    report = write_report(tmp_path, tmp_path / "out").read_text()
    assert "| env | algo | tau=0.1 | tau=0.5 | tau=0.9 | adaptive |" in report
    assert "| maze-u_shape r=1 | dqn | 0.300 ± 0.000 | 0.600 ± 0.000 | 0.500 ± 0.000 | 0.700 ± 0.000 |" in report
    assert (tmp_path / "out" / "radius_sweep.png").exists()


def test_a_malformed_metrics_file_is_named(tmp_path):
    d = make_run(tmp_path, "bad", ret=0.5)
    (d / "metrics.csv").write_text("frames,return_mean\n1000,abc\n")
    with pytest.raises(ReportError, match=r"bad/metrics.csv: line 2: not a number: return_mean='abc'"):
        load_run(d)
    (d / "metrics.csv").write_text("step,value\n1,2\n")
    with pytest.raises(ReportError, match=r"bad/metrics.csv: not a metrics file"):
        load_run(d)
    (d / "metrics.csv").write_text("frames,return_mean\n1000,0.5,7\n")
    with pytest.raises(ReportError, match=r"line 2: 3 fields, the header has 2"):
        load_run(d)
    (d / "metrics.csv").write_text("frames,return_mean\n1000,0.5\n2000,0.")
    with pytest.raises(ReportError, match=r"line 3: unfinished last line"):
        load_run(d)


def test_one_bad_run_is_skipped_and_named_and_the_report_covers_the_rest(tmp_path):
    for seed, ret in enumerate([0.2, 0.4]):
        make_run(tmp_path, f"osfd{seed}", seed=seed, ret=ret)
    bad = make_run(tmp_path, "osfd2", seed=2, ret=0.9)
    (bad / "metrics.csv").write_text("frames,return_mean,success_rate\n1000,0.5,0.5\n2000,0.8")  # torn by a kill
    broken = make_run(tmp_path, "osfd3", seed=3, ret=0.9)
    (broken / "eval.json").write_text("{not json")
    with pytest.warns(UserWarning, match=r"run skipped: .*osfd2/metrics.csv: line 3: unfinished last line"):
        runs = find_runs(tmp_path)
    assert [r.path.name for r in runs] == ["osfd0", "osfd1"]
    report = write_report(tmp_path, tmp_path / "out").read_text()
    assert "| maze-u_shape r=1 | dqn-osfd | 0.300 ± 0.100 |" in report  # the two good runs only
    assert "2 skipped (unreadable, see below)" in report and "## Skipped runs" in report
    assert "osfd2/metrics.csv: line 3: unfinished last line" in report and "osfd3/eval.json" in report


def test_the_command_line_warns_of_a_skipped_run_and_writes_the_report(tmp_path):
    import subprocess
    import sys

    make_run(tmp_path, "good", ret=0.5)
    bad = make_run(tmp_path, "bad", seed=1, ret=0.5)
    (bad / "metrics.csv").write_text("frames,return_mean\n1000,abc\n")
    proc = subprocess.run([sys.executable, "-m", "osfd_torchrl.report", str(tmp_path)], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    assert "warning: run skipped: " in proc.stderr and "bad/metrics.csv: line 2" in proc.stderr
    assert (tmp_path / "report" / "report.md").exists()


def test_two_runs_with_the_same_seed_in_one_cell_are_refused(tmp_path):
    make_run(tmp_path, "a/seed0", seed=0, ret=0.2)
    make_run(tmp_path, "b/seed0", seed=0, ret=0.4)  # the same cell again: not a second seed
    make_run(tmp_path, "ann/seed0", family="ann", seed=0, ret=0.4)  # another cell: fine
    with pytest.raises(ReportError, match=r"a/seed0 and .*b/seed0 are both maze-u_shape r=1 / dqn-osfd with seed 0"):
        scan_runs(tmp_path)
    with pytest.raises(ReportError, match="with seed 0"):
        write_report(tmp_path, tmp_path / "out")


def test_no_runs_and_bad_eval_are_errors(tmp_path):
    with pytest.raises(ReportError, match="no run found"):
        find_runs(tmp_path)
    d = make_run(tmp_path, "r", ret=0.5)
    (d / "eval.json").write_text("{not json")
    with pytest.raises(ReportError, match=r"no readable run; .*r/eval.json"):
        find_runs(tmp_path)


def test_the_command_line_names_a_bad_directory(tmp_path):
    import subprocess
    import sys

    proc = subprocess.run([sys.executable, "-m", "osfd_torchrl.report", str(tmp_path / "nope")],
                          capture_output=True, text=True)
    assert proc.returncode == 2 and "nope: no such directory" in proc.stderr


def test_runs_too_short_for_membrane_samples_do_not_break_the_report(tmp_path):
    import torch

    for seed in range(2):
        d = make_run(tmp_path, f"osfd{seed}", seed=seed, ret=0.5)
        torch.save({}, d / "membranes_training.pt")  # no logged point during training
        torch.save({"core0.lif0": torch.empty(0)}, d / "membranes.pt")
    report = write_report(tmp_path, tmp_path / "out").read_text()
    assert "| maze-u_shape r=1 | dqn-osfd | 0.500 ± 0.000 |" in report
    assert not (tmp_path / "out" / "membranes.png").exists()
