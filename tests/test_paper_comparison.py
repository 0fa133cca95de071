"""The paper comparison: the paper's orderings judged by a Welch t interval of the seed-mean difference."""

import yaml
from test_report import make_run

from osfd_torchrl.report.collect import find_runs
from osfd_torchrl.report.paper import comparison_markdown, paper_cells, paper_claims


def row_of(text, *needles):
    return next(line for line in text.splitlines() if all(n in line for n in needles))


def test_the_claims_are_the_orderings_of_the_papers_tables_in_the_direction_of_its_numbers():
    claims = paper_claims()
    assert len(claims) == 46 and len(set(claims)) == 46
    assert not [c for c in claims if "r=2" in c[0] or "room" in c[0] and "fixed" in c[2]]  # text-only orderings
    # where the paper's OSFD loses, the claim is the paper's winner over OSFD
    assert ("pacman-capsuleClassic r=1 noise=0.3", "dqn-drqn", "dqn-osfd") in claims
    assert ("dmlab-seekavoid_arena", "ppo-ann", "ppo-osfd") in claims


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


def test_a_difference_inside_the_margin_is_a_tie_not_a_contradiction(tmp_path):
    # every seed solves the maze; OSFD's paths a few decisions longer: returns 0.0004 apart, no spread
    for seed in range(3):
        make_run(tmp_path, f"osfd{seed}", family="osfd", seed=seed, ret=0.9990)
        make_run(tmp_path, f"ann{seed}", family="ann", seed=seed, ret=0.9994)
    text = comparison_markdown(find_runs(tmp_path))
    assert row_of(text, "dqn-osfd > dqn-ann", "-0.000").endswith("| tied |")
    assert "0 contradicted, 1 tied (within the margin)" in text


def test_the_tally_says_what_holds_after_holms_correction(tmp_path):
    spread = (0.10, -0.10, 0.05, -0.05, 0.0)
    for seed in range(5):  # a clear deficit against the ANN, two marginal ones (p 0.046, 0.034)
        make_run(tmp_path, f"osfd{seed}", family="osfd", seed=seed, ret=0.10 + 0.01 * seed)
        make_run(tmp_path, f"ann{seed}", family="ann", seed=seed, ret=0.90 - 0.01 * seed)
        make_run(tmp_path, f"drqn{seed}", family="drqn", seed=seed, ret=0.22 + spread[seed])
        snn = make_run(tmp_path, f"snn{seed}", family="snn", seed=seed, ret=0.23 + spread[seed])
        cfg = yaml.safe_load((snn / "config.yaml").read_text())
        cfg["model"]["time_steps"] = 4
        (snn / "config.yaml").write_text(yaml.safe_dump(cfg))
    text = comparison_markdown(find_runs(tmp_path))
    assert row_of(text, "dqn-osfd > dqn-drqn", "[").endswith("| contradicted |")
    assert "Of 3 claims with runs on both sides: 0 supported, 3 contradicted" in text
    # Holm: 0.034 > 0.05 / 2 stops after the ANN's
    assert "With Holm's correction over these 3 (family-wise 5%): 0 supported, 1 contradicted." in text
