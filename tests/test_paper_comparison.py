"""The paper comparison: the paper's orderings judged by a Welch t interval of the seed-mean difference."""

import json
import sys
from pathlib import Path

import yaml
from test_report import make_run

sys.path.insert(0, str(Path(__file__).parents[1] / "study"))
from paper import comparison_markdown, paper_cells, paper_claims  # noqa: E402

from osfd_torchrl.report.collect import find_runs
from osfd_torchrl.training.config import CONFIG_DIR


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
    p = f"{paper_osfd[0]:.3f} ± {paper_osfd[1]:.3f}"
    assert f"| maze-u_shape r=1 | dqn-osfd | 0.115 ± 0.011 (n=4) | - | {p}" in text  # no episodes in eval.json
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


def _unresolved_at_five_resolved_at_ten(tmp_path):
    """Ten seeds a side: the first five apart by little and noisily (not resolved), five more alike that widen
    the gap beyond doubt (contradicted)."""
    noise = (0.2, -0.2, 0.1, -0.1, 0.0)
    for seed in range(10):
        gap = 0.05 if seed < 5 else 0.6
        make_run(tmp_path, f"osfd{seed}", family="osfd", seed=seed, ret=0.5 + (noise[seed] if seed < 5 else 0.0))
        make_run(tmp_path, f"ann{seed}", family="ann", seed=seed, ret=0.5 + gap + 0.001 * seed)
    return find_runs(tmp_path)


def test_an_ordering_given_more_seeds_keeps_its_verdict_at_the_first_five_beside(tmp_path):
    text = comparison_markdown(_unresolved_at_five_resolved_at_ten(tmp_path))
    assert "verdict at seeds 0-4 |" in text
    assert row_of(text, "dqn-osfd > dqn-ann", "[").endswith("| contradicted | not resolved |")
    assert "at seeds 0-4 alone, of 1 claims with runs on both sides: 0 supported, 0 contradicted" in text
    assert "second look" in text


def test_with_five_seeds_a_cell_there_is_no_second_look_column(tmp_path):
    for seed in range(5):
        make_run(tmp_path, f"osfd{seed}", family="osfd", seed=seed, ret=0.1 + 0.01 * seed)
        make_run(tmp_path, f"ann{seed}", family="ann", seed=seed, ret=0.9 - 0.01 * seed)
    text = comparison_markdown(find_runs(tmp_path))
    assert "verdict at seeds 0-4" not in text and "second look" not in text


def test_a_study_that_plans_every_seed_at_once_shows_no_first_stage_verdicts(tmp_path):
    # the third edition runs 10 seeds a cell from the start: no ordering "got more seeds", so no second look
    text = comparison_markdown(_unresolved_at_five_resolved_at_ten(tmp_path), staged=False)
    assert row_of(text, "dqn-osfd > dqn-ann", "[").endswith("| contradicted |")
    assert "verdict at seeds 0-4" not in text and "got more" not in text and "second look" not in text
    assert "at seeds 0-4 alone" not in text.lower()


def _with_tau_max(run_dir, tau_max):
    cfg = yaml.safe_load((run_dir / "config.yaml").read_text())
    cfg["model"]["tau_max"] = tau_max
    (run_dir / "config.yaml").write_text(yaml.safe_dump(cfg))
    return run_dir


def test_a_sensitivity_run_is_labelled_kept_out_of_the_claims_and_compared_with_the_default(tmp_path):
    from osfd_torchrl.report.tables import tau_ablation_table

    for seed in range(3):  # same env and seeds as the default OSFD runs: no seed collision, no pooling
        _with_tau_max(make_run(tmp_path, f"osfd{seed}", family="osfd", seed=seed, ret=0.10 + 0.01 * seed), 0.9)
        _with_tau_max(make_run(tmp_path, f"cap{seed}", family="osfd", seed=seed, ret=0.95 + 0.01 * seed), 0.5)
        make_run(tmp_path, f"ann{seed}", family="ann", seed=seed, ret=0.90 - 0.01 * seed)
        make_run(tmp_path, f"fix{seed}", family="osfd_fixed", tau=0.5, seed=seed, ret=0.5)
    runs = find_runs(tmp_path)
    assert sorted({r.method for r in runs if r.config["model"]["family"] == "osfd"}) == [
        "dqn-osfd", "dqn-osfd (tau_max=0.5)"]
    text = comparison_markdown(runs)
    main, sens = text.split("## Sensitivity: OSFD with another leak range")
    assert "tau_max=0.5" not in main  # no row, claim or tally of the paper's sections holds it
    assert row_of(main, "dqn-osfd > dqn-ann", "[").endswith("| contradicted |")  # the default's 0.11, not pooled
    row = row_of(sens, "dqn-osfd (tau_max=0.5) - dqn-osfd", "final return")
    assert "0.960 ± 0.008 (n=3)" in row and "0.110 ± 0.008 (n=3)" in row and row.endswith("| supported |")
    assert "+0.850 [" in row and "Of 1 contrasts with runs on both sides: 1 supported" in sens
    adaptive = tau_ablation_table(runs).splitlines()[-1]
    assert "0.110 ± 0.008" in adaptive and "0.960" not in adaptive  # the ablation's adaptive column: default only


def _at_tuned(run_dir, **model):
    """A run made with ``+tuned=osfd`` (its run.json command) and the leak ``model`` in its config."""
    cfg = yaml.safe_load((run_dir / "config.yaml").read_text())
    cfg["model"].update(model)
    (run_dir / "config.yaml").write_text(yaml.safe_dump(cfg))
    command = "python -m osfd_torchrl.train +reproduce=ed3_maze_dqn env=u_shape +tuned=osfd seed=0"
    (run_dir / "run.json").write_text(json.dumps({"command": command}))
    return run_dir


def test_a_run_at_the_tuned_config_is_the_method_itself_and_only_a_change_from_it_is_labelled(tmp_path):
    tuned = yaml.safe_load((CONFIG_DIR / "tuned" / "osfd.yaml").read_text())["model"]
    leak = {k: tuned[k] for k in ("tau_max", "beta", "cos_center", "psi")}
    assert leak["tau_max"] != 0.9 and leak["beta"] != 5.0  # the tuned leak is not the default one
    for seed in range(3):
        _at_tuned(make_run(tmp_path, f"osfd{seed}", family="osfd", seed=seed, ret=0.95 + 0.01 * seed), **leak)
        _at_tuned(make_run(tmp_path, f"wide{seed}", family="osfd", seed=seed, ret=0.5), **{**leak, "tau_max": 0.9})
        make_run(tmp_path, f"ann{seed}", family="ann", seed=seed, ret=0.50 - 0.01 * seed)
    runs = find_runs(tmp_path)
    assert sorted({(r.method, r.is_sensitivity) for r in runs if r.config["model"]["family"] == "osfd"}) == [
        ("dqn-osfd", False), ("dqn-osfd (tau_max=0.9)", True)]
    main = comparison_markdown(runs).split("## Sensitivity")[0]
    assert row_of(main, "dqn-osfd > dqn-ann", "[").endswith("| supported |")  # the tuned runs, judged


def test_without_sensitivity_runs_there_is_no_sensitivity_section(tmp_path):
    for seed in range(2):
        make_run(tmp_path, f"osfd{seed}", family="osfd", seed=seed, ret=0.5)
    assert "Sensitivity" not in comparison_markdown(find_runs(tmp_path))


def test_the_labels_default_leak_is_the_one_the_osfd_config_trains_with(tmp_path):

    from osfd_torchrl.report.collect import _LEAK_DEFAULTS

    # else every default OSFD run would be relabelled a sensitivity run and leave the paper's tables
    conf = yaml.safe_load((CONFIG_DIR / "model" / "osfd.yaml").read_text())
    assert {k: conf[k] for k in _LEAK_DEFAULTS} == _LEAK_DEFAULTS and conf["tau_per_channel"] is False
    labels = []
    for i, change in enumerate([{"beta": 10}, {"beta": 10.0}, {"tau_per_channel": True}, {"tau_min": 0.1}]):
        d = make_run(tmp_path, f"r{i}", family="osfd")
        cfg = yaml.safe_load((d / "config.yaml").read_text())
        cfg["model"].update(change)
        (d / "config.yaml").write_text(yaml.safe_dump(cfg))
        labels.append(find_runs(d)[0].method)
    assert labels == ["dqn-osfd (beta=10)", "dqn-osfd (beta=10)", "dqn-osfd (tau_per_channel)", "dqn-osfd"]


def test_the_ablation_panels_reference_is_the_default_osfd_only_and_unfinished_sensitivity_runs_show_nothing(tmp_path):
    from osfd_torchrl.report.plots import curve_panels

    runs = {}
    for name, family, tau in [("osfd", "osfd", None), ("cap", "osfd", None), ("ann", "ann", None),
                              ("drqn", "drqn", None), ("f1", "osfd_fixed", 0.1), ("f5", "osfd_fixed", 0.5)]:
        d = make_run(tmp_path, name, family=family, tau=tau, ret=None if name == "cap" else 0.5)
        if name == "cap":
            _with_tau_max(d, 0.5)
        run = find_runs(d)[0]
        runs[run.method] = [run]
    panels = curve_panels(runs, "maze-u_shape r=1")
    assert [set(refs) for _, _, refs in panels] == [set(), {"dqn-osfd"}]
    assert "Sensitivity" not in comparison_markdown([g[0] for g in runs.values()])  # cap has not finished


def with_episodes(run, returns, lengths, **extra):
    """Give ``run``'s eval.json these evaluation episodes (and its mean)."""
    ev = json.loads((run / "eval.json").read_text())
    ev.update(returns=returns, lengths=lengths, mean=sum(returns) / len(returns), **extra)
    (run / "eval.json").write_text(json.dumps(ev))


def test_runs_playing_another_cells_episodes_are_counted_and_grouped(tmp_path):
    west = ([-300.0, -310.0, -290.0, -305.0, -295.0], [50, 60, 40, 55, 45])  # one policy, seed 0's episodes
    capsule = {"kind": "pacman", "label": "pacman-capsuleClassic"}
    for noise in (0.1, 0.3):
        for family in ("osfd", "ann"):
            run = make_run(tmp_path, f"{family}{noise}", family=family, seed=0, ret=0.0,
                           env={**capsule, "noise": noise})
            with_episodes(run, *west, **({"top_action_share": 1.0} if family == "osfd" and noise == 0.3 else {}))
    env = {**capsule, "noise": 0.1}
    with_episodes(make_run(tmp_path, "drqn", family="drqn", seed=0, ret=0.0, env=env), [-300.0, -310.0, -290.0,
                  -305.0, -296.0], west[1])  # one episode apart: another policy
    with_episodes(make_run(tmp_path, "osfd_s1", family="osfd", seed=1, ret=0.0, env=env), *west)  # other seed
    for family in ("osfd", "ann"):  # a solved deterministic maze: every episode alike, nothing told apart
        with_episodes(make_run(tmp_path, f"maze{family}", family=family, seed=0, ret=0.0), [0.99] * 3, [12] * 3)
    grid = {"kind": "pacman", "label": "pacman-smallGrid"}
    for family in ("osfd", "ann"):  # two ways to die: equal by chance as often as not, too weak to match
        with_episodes(make_run(tmp_path, f"grid{family}", family=family, seed=0, ret=0.0, env=grid),
                      [-508.0, -506.0, -508.0], [8, 16, 8])
    text = comparison_markdown(find_runs(tmp_path))
    section = text[text.index("## Final policies that play another cell's episodes"):].split("\n## ")[0]
    assert "| pacman-capsuleClassic r=1 noise=0.1 | dqn-osfd | 1 of 2 | 3 | not recorded |" in section
    assert "| pacman-capsuleClassic r=1 noise=0.3 | dqn-osfd | 1 of 1 | 3 | 1.000 ± 0.000 (n=1) |" in section
    assert "| pacman-capsuleClassic | 0 | 4 | 4 | -300.00 |" in section
    assert not {"drqn", "maze-u_shape", "smallGrid"} & set(section.replace("|", " ").split())
    greedy = row_of(text, "| pacman-capsuleClassic r=1 noise=0.3 | dqn-osfd | 1 |")
    assert greedy.endswith("| 1.000 ± 0.000 |")
    # the claims between those cells compare one policy with itself for seed 0 (of 1 with both sides)
    assert "| pacman-capsuleClassic r=1 noise=0.3 | dqn-osfd > dqn-ann | 1 | 1 |" in section
    assert "| pacman-capsuleClassic (radius=1) | dqn-osfd loses less than dqn-ann from noise 0.1 to 0.3 | 1 | 1 |" \
        in section
    assert "noise=0.1 | dqn-osfd > dqn-drqn" not in section  # drqn plays another policy


def test_action_digests_decide_a_match_where_both_runs_record_one(tmp_path):
    grid = {"kind": "pacman", "label": "pacman-smallGrid"}
    few = ([-508.0, -506.0], [8, 16])  # too few distinct episodes to match on them alone
    for family, digest in (("osfd", "ab12"), ("ann", "ab12"), ("drqn", "cd34")):
        with_episodes(make_run(tmp_path, family, family=family, seed=0, ret=0.0, env=grid), *few,
                      actions_sha256=digest)
    section = comparison_markdown(find_runs(tmp_path)).split("## Final policies that play")[1].split("\n## ")[0]
    assert "| pacman-smallGrid r=1 | dqn-osfd | 1 of 1 | 1 |" in section
    assert "| pacman-smallGrid r=1 | dqn-ann | 1 of 1 | 1 |" in section and "dqn-drqn" not in section


def test_without_matching_runs_there_is_no_such_section(tmp_path):
    for seed in range(2):
        with_episodes(make_run(tmp_path, f"osfd{seed}", seed=seed, ret=0.0), [0.5, 0.9], [30, 10])
        with_episodes(make_run(tmp_path, f"ann{seed}", family="ann", seed=seed, ret=0.0), [0.6, 0.9], [25, 10])
    assert "another cell's episodes" not in comparison_markdown(find_runs(tmp_path))


def _random(root, env_label, returns):
    (root / "random").mkdir(exist_ok=True)
    (root / "random" / (env_label.replace(" ", "_").replace("=", "") + ".json")).write_text(json.dumps(
        {"env": env_label, "policy": "uniform random actions", "episodes": len(returns), "returns": returns}))


def test_two_methods_that_both_sit_at_the_random_policys_return_are_both_at_chance_not_tied(tmp_path):
    from osfd_torchrl.report.collect import find_random

    for seed in range(4):  # both methods at the random policy's return, within the maze's 0.01 margin
        make_run(tmp_path, f"osfd{seed}", family="osfd", seed=seed, ret=0.100 + 0.001 * seed)
        make_run(tmp_path, f"ann{seed}", family="ann", seed=seed, ret=0.101 + 0.001 * seed)
    _random(tmp_path, "maze-u_shape r=1", [0.1 + 0.0005 * (i % 5) for i in range(100)])
    randoms = find_random(tmp_path)
    assert randoms and randoms[0].env == "maze-u_shape r=1"
    with_random = comparison_markdown(find_runs(tmp_path), randoms)
    row = row_of(with_random, "dqn-osfd > dqn-ann")
    assert row.endswith("| both at chance |")
    assert "1 both at chance (neither side told apart from random)" in with_random
    assert "`resolved orderings: 1 of 1`" in with_random
    without = comparison_markdown(find_runs(tmp_path))  # no random baseline: the same interval is a tie
    assert row_of(without, "dqn-osfd > dqn-ann").endswith("| tied |")


def test_a_learner_beside_a_method_at_chance_is_judged_as_before(tmp_path):
    from osfd_torchrl.report.collect import find_random

    for seed in range(4):
        make_run(tmp_path, f"osfd{seed}", family="osfd", seed=seed, ret=0.100 + 0.001 * seed)  # at chance
        make_run(tmp_path, f"ann{seed}", family="ann", seed=seed, ret=0.9 - 0.01 * seed)  # learned
    _random(tmp_path, "maze-u_shape r=1", [0.1 + 0.0005 * (i % 5) for i in range(100)])
    text = comparison_markdown(find_runs(tmp_path), find_random(tmp_path))
    assert row_of(text, "dqn-osfd > dqn-ann").endswith("| contradicted |")
    assert "`resolved orderings: 1 of 1`" in text


def test_the_cells_table_gives_each_cells_evaluation_episodes_from_its_runs(tmp_path):
    for seed, episodes in enumerate([20, 20, 10]):
        d = make_run(tmp_path, f"osfd{seed}", family="osfd", seed=seed, ret=0.5)
        data = json.loads((d / "eval.json").read_text())
        (d / "eval.json").write_text(json.dumps({**data, "episodes": episodes}))
    text = comparison_markdown(find_runs(tmp_path))
    assert "| maze-u_shape r=1 | dqn-osfd | 0.500 ± 0.000 (n=3) | 10-20 |" in text


def test_cells_whose_runs_come_from_several_commits_are_named_with_their_runs(tmp_path):
    for seed, commit in enumerate(["aaaaaaa1", "aaaaaaa1", "bbbbbbb2"]):
        d = make_run(tmp_path, f"osfd{seed}", family="osfd", seed=seed, ret=0.5)
        (d / "run.json").write_text(json.dumps({"commit": commit, "command": "python -m osfd_torchrl.train"}))
    text = comparison_markdown(find_runs(tmp_path))
    assert "1 of 1 cells pool runs made at more than one commit" in text
    assert "| maze-u_shape r=1 | dqn-osfd | aaaaaaa (2), bbbbbbb (1) |" in text


def _with_epsilon(run_dir, mean, epsilon=0.05):
    data = json.loads((run_dir / "eval.json").read_text())
    data["epsilon_eval"] = {"epsilon": epsilon, "episodes": 20, "mean": mean, "std": 0.0, "returns": [mean]}
    (run_dir / "eval.json").write_text(json.dumps(data))


def test_the_epsilon_greedy_evaluation_is_judged_beside_the_greedy_one(tmp_path):
    # greedy: OSFD far below the ANN; epsilon 0.05: OSFD above it (its greedy policy loops, a little noise frees it)
    for seed in range(4):
        osfd = make_run(tmp_path, f"osfd{seed}", family="osfd", seed=seed, ret=0.1 + 0.01 * seed)
        ann = make_run(tmp_path, f"ann{seed}", family="ann", seed=seed, ret=0.9 - 0.01 * seed)
        _with_epsilon(osfd, 0.9 - 0.01 * seed)
        _with_epsilon(ann, 0.5 + 0.01 * seed)
    text = comparison_markdown(find_runs(tmp_path))
    assert "| verdict | epsilon 0.05 [95% CI] | verdict (epsilon 0.05) |" in text
    row = row_of(text, "dqn-osfd > dqn-ann", "[")
    assert "| contradicted | +0.370 [" in row and row.endswith("| supported |")
    assert "Judged by the epsilon 0.05 evaluation" in text and "`epsilon 0.05: resolved orderings: 1 of 1`" in text


def test_without_epsilon_greedy_evaluations_the_claims_table_has_no_epsilon_columns(tmp_path):
    for seed in range(3):
        make_run(tmp_path, f"osfd{seed}", family="osfd", seed=seed, ret=0.1 + 0.01 * seed)
        make_run(tmp_path, f"ann{seed}", family="ann", seed=seed, ret=0.9 - 0.01 * seed)
    text = comparison_markdown(find_runs(tmp_path))
    assert "epsilon 0.05" not in text and "verdict (epsilon" not in text and "beside this one" not in text


def test_the_previous_editions_verdicts_stand_beside_this_ones_ordering_by_ordering(tmp_path):
    from paper import write_comparison

    old, new = tmp_path / "old", tmp_path / "new"
    for seed in range(5):  # the earlier edition: OSFD below the ANN; this one: above it, greedy and epsilon-greedy
        make_run(old, f"osfd{seed}", family="osfd", seed=seed, ret=0.1 + 0.01 * seed)
        make_run(old, f"ann{seed}", family="ann", seed=seed, ret=0.9 - 0.01 * seed)
        make_run(old, f"drqn{seed}", family="drqn", seed=seed, ret=0.5 + 0.01 * seed)
    for seed in range(10):
        _with_epsilon(make_run(new, f"osfd{seed}", family="osfd", seed=seed, ret=0.9 - 0.001 * seed), 0.8)
        _with_epsilon(make_run(new, f"ann{seed}", family="ann", seed=seed, ret=0.5 + 0.01 * seed), 0.8)
    text = write_comparison(new, tmp_path / "out", previous=old).read_text()
    section = text.split("## The second edition beside this one")[1].split("\n## ")[0]
    assert "| this edition, epsilon 0.05 | greedy verdict: same or changed |" in section
    row = row_of(section, "dqn-osfd > dqn-ann")
    assert row == ("| maze-u_shape r=1 | dqn-osfd > dqn-ann | contradicted (5/5) | supported (10/10) | tied | "
                   "changed |")
    assert row_of(section, "dqn-osfd > dqn-drqn").endswith("| contradicted (5/5) | not run (-) | not run | - |")
    assert "second edition 2 of 2; this edition, greedy 1 of 1; epsilon 0.05: 1 of 1." in section
    alone = write_comparison(new, tmp_path / "alone").read_text()
    assert "beside this one" not in alone


def test_the_second_editions_verdicts_beside_the_third_are_those_its_own_report_gives():
    from paper import _verdicts_by_claim

    from osfd_torchrl.report.collect import find_random
    from osfd_torchrl.report.tables import final_mean

    root = Path(__file__).parents[1] / "study" / "results" / "reproduction"
    got = _verdicts_by_claim(find_runs(root / "runs"), final_mean, find_random(root / "runs"))
    table = (root / "comparison.md").read_text().split("## The paper's orderings, tested")[1].split("\n## ")[0]
    rows = [[c.strip() for c in line.strip("|").split("|")] for line in table.splitlines()
            if line.startswith("| ") and " > " in line]
    assert len(rows) == len(got) == 44
    assert {(r[0], r[1]): r[4] for r in rows} == {k: v for k, (v, _) in got.items()}
