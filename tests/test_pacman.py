"""Pac-Man: every rule on a small hand-made layout, the layouts, the observation, and the batched engine."""

import numpy as np
import pytest
import torch

from osfd_torchrl.envs import LAYOUT_NAMES, PacmanEnv, PacmanTorchEnv, load_layout
from osfd_torchrl.envs.pacman.batched import BatchedPacman
from osfd_torchrl.envs.pacman.layout import parse_layout
from osfd_torchrl.envs.pacman.rules import PacmanGame

N, S, E, W, STOP = range(5)


def game(text, policy="random"):
    return PacmanGame(parse_layout(text), policy)


def test_eating_food_scores_nine_for_the_step():
    g = game("%%%%%%\n%P..%%\n%%%%%%")
    assert g.step(E, []) == (9.0, False)
    assert g.food_left == 1


def test_the_last_food_wins_with_the_bonus():
    g = game("%%%%\n%P.%\n%%%%")
    assert g.step(E, []) == (509.0, True)
    assert g.win and not g.lose


def test_an_illegal_move_is_a_stop_and_costs_the_step():
    g = game("%%%%%\n%P.%%\n%%%%%")
    assert g.step(N, []) == (-1.0, False)
    assert g.pacman == [1, 1]


def test_touching_a_ghost_loses_500_and_ends_the_game():
    g = game("%%%%%\n%P G%\n%%%%%")
    # Pac-Man steps next to the ghost; the ghost's only move (no reversing, no stop) reaches him
    assert g.step(E, [0.5]) == (-501.0, True)
    assert g.lose


def test_capsule_then_scared_ghost_scores_200_and_sends_it_home():
    g = game("%%%%%%%%%\n%Po   G%%\n%%%%%%%%%")
    assert g.step(E, [0.5]) == (-1.0, False)  # capsule: 0 points, every ghost scared
    ghost = g.ghosts[0]
    assert ghost.scared == 39 and ghost.pos == [2, 11]  # moved half a cell west (half speed)
    assert g.step(E, [0.5]) == (-1.0, False)
    assert ghost.pos == [2, 10]  # between cells it kept its direction
    # Pac-Man at column 4, the ghost moves to 4.5: 0.5 apart counts as touching (<= 0.7)
    assert g.step(E, [0.5]) == (199.0, False)
    assert ghost.pos == list(ghost.start) and ghost.scared == 0


def test_scared_timer_runs_out_after_40_ghost_moves_and_snaps_to_the_grid():
    g = game("%%%%%%%%%%\n%Po%    G%\n%%%%%%%%%%")  # the ghost cannot reach Pac-Man
    rng = np.random.default_rng(0)
    g.step(E, rng.random(1))
    timers = [g.ghosts[0].scared]
    for _ in range(45):
        g.step(STOP, rng.random(1))
        timers.append(g.ghosts[0].scared)
    assert timers[:40] == list(range(39, -1, -1)) and timers[40:] == [0] * 6
    assert all(p % 2 == 0 for p in g.ghosts[0].pos)


def test_a_ghost_never_reverses_in_a_corridor_and_never_stops():
    text = "%%%%%%%%%%%%\n%P%        %\n%%%    G   %\n%%%%%%%%%%%%"
    g = game(text)
    rng = np.random.default_rng(1)
    walls = g.walls
    for _ in range(300):
        before = list(g.ghosts[0].pos)
        d_before = g.ghosts[0].direction
        g.step(STOP, rng.random(1))
        ghost = g.ghosts[0]
        assert ghost.pos != before, "ghosts never stop"
        r, c = before[0] // 2, before[1] // 2
        n_open = sum(not walls[r + dr, c + dc] for dr, dc in ((-1, 0), (1, 0), (0, 1), (0, -1)))
        reversed_ = d_before != STOP and ghost.direction == (d_before ^ 1)
        if reversed_:
            assert n_open == 1, "a reversal happens only at a dead end"


def test_directional_ghost_chases_with_the_given_probability():
    lay = parse_layout("%%%%%%%\n%P    %\n%%%%% %\n%%%%%G%\n%%%%%%%")
    g = PacmanGame(lay, "directional", prob=1.0)
    g.step(STOP, [0.99])
    assert g.ghosts[0].pos == [4, 10]  # its only move anyway (north)
    g2 = PacmanGame(parse_layout("%%%%%%%\n%P  G %\n%%%%%%%"), "directional", prob=1.0)
    for u in (0.0, 0.49, 0.51, 0.999):
        g2.reset()
        g2.step(STOP, [u])
        assert g2.ghosts[0].direction == W  # towards Pac-Man, whatever the draw


@pytest.mark.parametrize("name, size, ghosts, food, caps", [
    ("smallGrid", (7, 7), 1, 2, 0), ("mediumGrid", (8, 7), 1, 4, 0), ("mediumClassic", (20, 11), 2, 97, 2),
    ("minimaxClassic", (9, 5), 3, 2, 0), ("openClassic", (25, 9), 1, 86, 1),
    ("originalClassic", (28, 27), 4, 229, 4), ("trappedClassic", (8, 5), 2, 4, 0),
    ("trickyClassic", (20, 13), 4, 114, 6), ("capsuleClassic", (19, 7), 3, 23, 3),
    ("contestClassic", (20, 9), 3, 69, 6), ("smallClassic", (20, 7), 2, 55, 2),
])
def test_the_eleven_layouts_have_the_documented_facts_and_are_connected(name, size, ghosts, food, caps):
    lay = load_layout(name)
    assert (lay.width, lay.height) == size
    assert (len(lay.ghosts), int(lay.food.sum()), int(lay.capsules.sum())) == (ghosts, food, caps)
    seen, todo = {lay.pacman}, [lay.pacman]
    while todo:
        r, c = todo.pop()
        for nxt in ((r + 1, c), (r - 1, c), (r, c + 1), (r, c - 1)):
            if nxt not in seen and not lay.walls[nxt]:
                seen.add(nxt)
                todo.append(nxt)
    targets = {tuple(x) for x in np.argwhere(lay.food | lay.capsules)} | set(lay.ghosts)
    assert targets <= seen, f"unreachable: {sorted(targets - seen)}"
    assert name in LAYOUT_NAMES


@pytest.mark.parametrize("text, match", [
    ("%%%%\n%P.%\n%%%", r"line 3 has 3 characters.*ragged"),
    ("%%%%\n%..%\n%%%%", "exactly one Pac-Man"),
    ("%%%%\n%Px%\n%%%%", r"unknown character 'x' at line 2, column 3"),
])
def test_bad_layouts_name_the_line_and_column(text, match):
    with pytest.raises(ValueError, match=match):
        parse_layout(text)


def test_a_user_layout_file_or_string_works(tmp_path):
    path = tmp_path / "mine.lay"
    path.write_text("%%%%%\n%P.G%\n%%%%%\n")
    assert load_layout(str(path)).ghosts == ((1, 3),)
    env = PacmanEnv("%%%%%\n%P.G%\n%%%%%")
    assert env.reset(seed=0)[0].shape == (6, 3, 3)
    with pytest.raises(ValueError, match="unknown Pac-Man layout"):
        load_layout("noSuchLayout")


def test_window_is_padded_as_wall_at_the_corner():
    env = PacmanEnv("%%%%%\n%P..%\n%...%\n%%%%%", radius=2)
    obs, _ = env.reset(seed=0)
    walls = obs[0]
    # Pac-Man at (1, 1): rows/cols 0..2 of the 5x5 window lie at map rows/cols -1..1
    assert walls[0].all() and walls[:, 0].all()  # outside the map
    assert walls[1, 1:].tolist() == [1, 1, 1, 1] and walls[2, 1] == 1  # the border walls
    assert obs[5, 2, 2] == 1 and obs[1, 2, 3] == 1  # Pac-Man centred, food to his east


def test_noise_follows_the_seed_and_spares_pacmans_cell():
    a = PacmanEnv("mediumClassic", radius=2, noise=0.5)
    b = PacmanEnv("mediumClassic", radius=2, noise=0.5)
    oa, ob = a.reset(seed=3)[0], b.reset(seed=3)[0]
    assert np.array_equal(oa, ob)
    clean = PacmanEnv("mediumClassic", radius=2).reset(seed=3)[0]
    assert not np.array_equal(oa, clean) and np.array_equal(oa[:, 2, 2], clean[:, 2, 2])
    for _ in range(5):
        act = a.action_space.sample()
        assert np.array_equal(a.step(act)[0], b.step(act)[0])


@pytest.mark.parametrize("kwargs, match", [(dict(radius=0), "radius"), (dict(radius=5), "radius"),
                                           (dict(noise=1.0), "noise"), (dict(noise=-0.1), "noise")])
def test_bad_options_are_rejected(kwargs, match):
    with pytest.raises(ValueError, match=match):
        PacmanEnv("smallGrid", **kwargs)
    with pytest.raises(ValueError, match=match):
        PacmanTorchEnv("smallGrid", **kwargs)


def test_an_action_outside_the_space_is_rejected():
    env = PacmanEnv("smallGrid")
    env.reset(seed=0)
    with pytest.raises(ValueError, match="outside the action space"):
        env.step(7)
    tenv = PacmanTorchEnv("smallGrid", num_envs=2)
    td = tenv.reset()
    td["action"] = torch.tensor([[2, 0, 0, 0, 0], [0, 1, 0, 0, 0]])
    with pytest.raises(ValueError, match="one-hot"):
        tenv.step(td)


def test_rendering_gives_an_image_and_text():
    env = PacmanEnv("smallGrid", render_mode="rgb_array")
    env.reset(seed=0)
    img = env.render()
    assert img.shape == (56, 56, 3) and img.dtype == np.uint8 and img.max() > 0
    text = PacmanEnv("smallGrid", render_mode="ansi")
    text.reset(seed=0)
    assert text.render().splitlines()[5].startswith("%P")


@pytest.mark.parametrize("name", ["smallGrid", "mediumClassic", "capsuleClassic", "trickyClassic", "originalClassic"])
@pytest.mark.parametrize("policy", ["random", "directional"])
def test_batched_engine_plays_the_same_games_as_the_reference(name, policy):
    lay = load_layout(name)
    B, steps = 6, 250
    batched = BatchedPacman(lay, B, policy)
    refs = [PacmanGame(lay, policy) for _ in range(B)]
    rng = np.random.default_rng(11)
    finished = 0
    for _ in range(steps):
        actions = rng.integers(0, 5, B)
        u = rng.random((B, batched.G))
        delta, over = batched.step(actions, u)
        for b, ref in enumerate(refs):
            d, o = ref.step(int(actions[b]), u[b])
            assert d == delta[b] and o == over[b]
            assert ref.pacman == batched.pacman[b].tolist()
            assert [g.pos for g in ref.ghosts] == batched.gpos[b].tolist()
            assert [g.scared for g in ref.ghosts] == batched.gscared[b].tolist()
            assert ref.score == batched.score[b]
        if over.any():
            finished += int(over.sum())
            batched.reset(over)
            for b in np.flatnonzero(over):
                refs[b].reset()
    assert finished > 0


def test_torchrl_env_partial_reset_keeps_the_other_boards():
    env = PacmanTorchEnv("smallGrid", num_envs=3, seed=0)
    td = env.reset()
    td["action"] = env.action_spec.zero()
    td["action"][:, E] = 1
    env.step(td)
    before = env.engine.pacman.copy()
    env.reset(td.empty().set("_reset", torch.tensor([[True], [False], [False]])))
    assert env.engine.pacman[0].tolist() == list(env.layout.pacman)
    assert np.array_equal(env.engine.pacman[1:], before[1:])


def test_the_native_counters_equal_what_torchrls_transforms_write():
    """PacmanTorchEnv writes is_init, step_count and episode_reward itself: through a collector-like loop with
    partial resets they equal InitTracker, StepCounter and RewardSum on the same env."""
    from torchrl.envs import Compose, InitTracker, RewardSum, StepCounter, TransformedEnv, check_env_specs

    from osfd_torchrl.envs import make_env

    native = make_env("pacman:smallGrid", num_envs=4, seed=3, max_steps=6)
    assert not list(native.transform)  # no transform per step
    check_env_specs(native)
    # the same engine with the transforms on top, the env's own keys renamed away
    wrapped = TransformedEnv(PacmanTorchEnv("smallGrid", num_envs=4, seed=3, max_steps=6),
                             Compose(InitTracker(init_key="t_init"), StepCounter(step_count_key="t_steps"),
                                     RewardSum(in_keys=["reward"], out_keys=["t_reward"])))
    torch.manual_seed(0)
    a, b = native.reset(), wrapped.reset()
    for step in range(40):
        for key, tkey in (("is_init", "t_init"), ("step_count", "t_steps"), ("episode_reward", "t_reward")):
            torch.testing.assert_close(a[key], b[tkey].to(a[key].dtype), msg=f"{key} at step {step}")
        action = native.action_spec.rand()
        a["action"], b["action"] = action, action.clone()
        _, a = native.step_and_maybe_reset(a)
        _, b = wrapped.step_and_maybe_reset(b)
