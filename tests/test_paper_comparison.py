"""The paper comparison: claims judged by a bootstrap interval of the seed-mean difference."""

import numpy as np
from test_report import make_run

from osfd_torchrl.report.collect import find_runs
from osfd_torchrl.report.paper import bootstrap_diff, comparison_markdown, paper_cells, verdict


def test_bootstrap_interval_is_deterministic_and_brackets_the_difference():
    a, b = [0.9, 1.0, 0.95, 0.8, 1.0], [0.1, 0.5, 0.3, 0.2, 0.4]
    d, lo, hi = bootstrap_diff(a, b)
    assert d == np.mean(a) - np.mean(b)
    assert lo < d < hi and lo > 0
    assert bootstrap_diff(a, b) == (d, lo, hi)


def test_verdicts_follow_the_interval_sign():
    assert verdict(0.1, 0.5) == "supported"
    assert verdict(-0.5, -0.1) == "contradicted"
    assert verdict(-0.1, 0.5) == "not resolved"


def test_a_claim_our_runs_contradict_is_reported_as_contradicted(tmp_path):
    for seed in range(4):
        make_run(tmp_path, f"osfd{seed}", family="osfd", seed=seed, ret=0.1 + 0.01 * seed)
        make_run(tmp_path, f"ann{seed}", family="ann", seed=seed, ret=0.9 - 0.01 * seed)
    make_run(tmp_path, "drqn0", family="drqn", seed=0, ret=0.5)  # one seed: no interval
    text = comparison_markdown(find_runs(tmp_path))
    paper_osfd = paper_cells()[("maze-u_shape r=1", "dqn-osfd")]
    assert f"| maze-u_shape r=1 | dqn-osfd | 0.115 ± 0.011 (n=4) | {paper_osfd[0]:.3f} ± {paper_osfd[1]:.3f}" in text
    row = next(line for line in text.splitlines() if "dqn-osfd > dqn-ann" in line)
    assert row.endswith("| contradicted |") and "-0.770 [" in row
    assert "1 contradicted" in text
    assert "too few seeds" in next(line for line in text.splitlines() if "dqn-osfd > dqn-drqn" in line)
