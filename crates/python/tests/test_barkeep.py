"""The Python package's suite: run by .ci/run on the installed package (`pip install
./crates/python`), with BARKEEP_BIN pointing at the `barkeep` binary for the comparisons with
the command line (those tests skip, saying so, without it)."""

import _thread
import json
import os
import subprocess
import threading
import time

import numpy as np
import pytest

import barkeep

TIGER_VALUE = 19.37  # APPL SARSOP's value of Tiger at the uniform belief


@pytest.fixture(scope="module")
def tiger():
    return barkeep.load("tiger")


@pytest.fixture(scope="module")
def tiger_policy(tiger):
    return barkeep.solve(tiger, algo="sarsop", timeout=5)


def barkeep_bin():
    path = os.environ.get("BARKEEP_BIN")
    if not path or not os.path.exists(path):
        pytest.skip("SKIPPED: set BARKEEP_BIN to the barkeep binary to compare with the CLI")
    return path


def test_tiger_solves_to_its_known_value(tiger, tiger_policy):
    assert (tiger.n_states, tiger.n_actions, tiger.n_observations) == (2, 3, 2)
    assert tiger.discount == 0.95
    b = tiger.initial_belief
    assert isinstance(b, np.ndarray) and b.tolist() == [0.5, 0.5]
    v = tiger_policy.value(b)
    assert abs(v - TIGER_VALUE) < 0.01, v
    # a list works as well as an array
    assert tiger_policy.value([0.5, 0.5]) == v
    r = tiger_policy.report
    assert r["algo"] == "sarsop" and r["termination"] == "precision"
    assert r["lower_bound"] <= r["upper_bound"] and r["gap"] <= 1e-3
    # at the uniform belief Tiger's optimal action is to listen
    assert tiger.actions[tiger_policy.action(b)] == "listen"
    # sure of the tiger's side, open the other door
    opened = tiger.actions[tiger_policy.action([1.0, 0.0])]
    assert opened.startswith("open"), opened


def test_alphas_are_numpy_rows_with_their_actions(tiger, tiger_policy):
    a = tiger_policy.alphas
    assert a.shape == (len(tiger_policy), tiger.n_states)
    assert len(tiger_policy.actions) == a.shape[0]
    b = np.array([0.3, 0.7])
    assert abs((a @ b).max() - tiger_policy.value(b)) < 1e-12
    rebuilt = barkeep.policy_from_alphas(a.tolist(), tiger_policy.actions, tiger.n_actions)
    assert rebuilt.value(b) == tiger_policy.value(b)


def test_every_algorithm_runs_and_bounds_sit_on_their_side(tiger):
    for algo in ["sarsop", "perseus", "pbvi", "qmdp", "fib", "blind"]:
        p = barkeep.solve(tiger, algo=algo, timeout=5, precision=1e-2)
        v = p.value(tiger.initial_belief)
        if algo in ("qmdp", "fib"):
            assert v >= TIGER_VALUE - 0.01, (algo, v)
        elif algo == "blind":
            assert v <= TIGER_VALUE + 0.01, (algo, v)
        else:
            assert 15 < v <= TIGER_VALUE + 0.01, (algo, v)


def test_bad_arguments_are_value_errors(tiger):
    with pytest.raises(ValueError, match="expected sarsop"):
        barkeep.solve(tiger, algo="nope")
    with pytest.raises(ValueError, match="timeout"):
        barkeep.solve(tiger, timeout=-1)
    with pytest.raises(ValueError, match="no such file"):
        barkeep.load("no/such/model.pomdp")
    with pytest.raises(ValueError, match="entries"):
        barkeep.solve(tiger, timeout=1).value([1.0])
    with pytest.raises(ValueError, match="out of range"):
        tiger.step(5, 0, 1)
    with pytest.raises(ValueError, match="episodes"):
        barkeep.evaluate(tiger, barkeep.solve(tiger, timeout=1), episodes=0)


def test_a_broken_file_says_where(tmp_path):
    bad = tmp_path / "bad.pomdp"
    bad.write_text("discount: 0.95\nvalues: reward\nstates: 2\nactions: 2\nobservations: 2\nT: 0 : 0 : 7 1.0\n")
    with pytest.raises(ValueError) as e:
        barkeep.load(str(bad))
    assert "bad.pomdp:6" in str(e.value), str(e.value)


def test_files_round_trip(tmp_path, tiger, tiger_policy):
    path = tmp_path / "tiger.pomdp"
    tiger.write(str(path))
    again = barkeep.load(str(path))
    assert again.to_pomdp() == tiger.to_pomdp()
    assert barkeep.parse(path.read_text()).n_states == 2
    pol = tmp_path / "tiger.policy"
    tiger_policy.write(str(pol), model_name="tiger")
    back = barkeep.read_policy(again, str(pol))
    for b in ([0.5, 0.5], [0.9, 0.1], [0.2, 0.8]):
        assert abs(back.value(b) - tiger_policy.value(b)) < 1e-9
    # an output never replaces a file that is not a regular file
    with pytest.raises(ValueError, match="directory"):
        tiger.write(str(tmp_path))


def test_builtin_generators():
    rs = barkeep.load("rocksample_4_4")
    assert rs.n_states == 257 and rs.n_actions == 9
    tag = barkeep.load("tag")
    assert tag.n_states == 870


def test_evaluation_has_a_ci_around_the_value(tiger, tiger_policy):
    r = barkeep.evaluate(tiger, tiger_policy, episodes=2000, seed=1)
    assert r["episodes"] == 2000
    lo, hi = r["ci95"]
    assert lo < TIGER_VALUE < hi, r
    # the same seed gives the same returns
    assert barkeep.evaluate(tiger, tiger_policy, episodes=2000, seed=1) == r


def test_online_planners_evaluate_deterministically(tiger):
    for planner in ["pomcp", "pomcpow", "pft"]:
        r = barkeep.evaluate_planner(tiger, planner, episodes=20, simulations=300, seed=3)
        assert r["episodes"] == 20 and r["simulations_per_s"] > 0, r
        again = barkeep.evaluate_planner(tiger, planner, episodes=20, simulations=300, seed=3)
        assert again["mean"] == r["mean"], planner
    with pytest.raises(ValueError, match="pomcp, pomcpow, pft or despot"):
        barkeep.evaluate_planner(tiger, "dqn")
    # DESPOT: 20-step episodes keep it short
    r = barkeep.evaluate_planner(
        tiger, "despot", episodes=10, simulations=100, steps=20, seed=3, rollout="uniform"
    )
    assert r["episodes"] == 10 and r["mean"] > -14.0, r  # listening forever earns -12.8


def test_online_planners_match_the_cli(tiger):
    exe = barkeep_bin()
    out = subprocess.run(
        [exe, "eval", "tiger", "--planner", "pomcp", "--simulations", "300", "--sim-num", "20", "--seed", "3", "--json", "-q"],
        check=True, capture_output=True, text=True,
    )
    cli = json.loads(out.stdout)
    ours = barkeep.evaluate_planner(tiger, "pomcp", episodes=20, simulations=300, seed=3)
    assert ours["mean"] == cli["mean"] and ours["ci95"] == cli["ci95"]


def test_beliefs_exact_and_particles(tiger):
    b = barkeep.update_belief(tiger, tiger.initial_belief, 0, 0)
    assert np.allclose(b, [0.85, 0.15])
    b2 = barkeep.update_belief(tiger, b, 0, 0)
    assert b2[0] > b[0]
    p = barkeep.Particles(tiger, 4000, seed=2)
    assert len(p) == 4000 and abs(p.weights.sum() - 1) < 1e-9
    p.update(0, 0)
    assert abs(p.distribution()[0] - 0.85) < 0.05
    with pytest.raises(ValueError, match="sum"):
        barkeep.update_belief(tiger, [0.9, 0.9], 0, 0)


def test_an_impossible_observation_is_an_error():
    m = barkeep.parse(
        "discount: 0.9\nvalues: reward\nstates: 2\nactions: 1\nobservations: 2\n"
        "T: 0 identity\nO: 0 : 0 : 0 1.0\nO: 0 : 1 : 1 1.0\nR: 0 : * : * : * 1\n"
    )
    with pytest.raises(ValueError):
        barkeep.update_belief(m, [1.0, 0.0], 0, 1)


def test_a_planner_keeps_its_tree_between_steps(tiger):
    for make in (barkeep.Pomcp, barkeep.Pomcpow, barkeep.Pft):
        planner = make(tiger, simulations=2000, seed=1)
        a = planner.search()
        assert tiger.actions[a] == "listen", make
        assert planner.last_search["simulations"] == 2000
        planner.update(a, 0)
        planner.search()
    timed = barkeep.Pomcp(tiger, time_per_step=0.05)
    timed.search()
    assert timed.last_search["simulations"] > 10


def test_pomcp_plans_on_a_model_written_in_python():
    model = barkeep.examples.Tiger()
    planner = barkeep.Pomcp(model, simulations=3000, depth=20, exploration=110, seed=4)
    actions = []
    for _ in range(8):
        a = planner.search()
        actions.append(a)
        if a != "listen":
            break
        planner.update(a, "tiger-left")
    # listen first; after a few growls on the left (uniformly random rollouts need a few more
    # than the optimal two), open the right door
    assert actions[0] == "listen" and actions[-1] == "open-right", actions
    # the same seed, the same decisions
    again = barkeep.Pomcp(model, simulations=3000, depth=20, exploration=110, seed=4)
    for a in actions:
        assert again.search() == a
        again.update(a, "tiger-left")
    assert planner.steps > 3000


def test_a_python_models_error_is_raised():
    class Broken(barkeep.examples.Tiger):
        def step(self, state, action, rng):
            raise RuntimeError("the model broke")

    planner = barkeep.Pomcp(Broken(), simulations=10)
    with pytest.raises(RuntimeError, match="the model broke"):
        planner.search()

    class Short(barkeep.examples.Tiger):
        def step(self, state, action, rng):
            return state, "x"

    with pytest.raises(ValueError, match="returned 2 values"):
        barkeep.Pomcp(Short(), simulations=10).search()


def test_the_pouring_task_returns_the_cli_figures():
    r = barkeep.pour.evaluate("equal-split", 2, "greedy", episodes=20)
    assert r["episodes"] == 20 and r["seed_role"] == "reporting"
    lo, hi = r["ci95"]
    assert lo <= r["mean_error_pct"] <= hi
    with pytest.raises(ValueError, match="planner"):
        barkeep.pour.evaluate(planner="oracle")
    exe = barkeep_bin()
    out = subprocess.run(
        [exe, "pour", "--planner", "greedy", "--task", "equal-split", "--glasses", "2", "--episodes", "20", "--json"],
        check=True, capture_output=True, text=True,
    )
    cli = json.loads(out.stdout)
    for d in (cli, r):
        d.pop("wall_s")
    assert r == cli


def test_ctrl_c_stops_a_long_solve():
    rs = barkeep.load("rocksample_7_8")
    threading.Timer(1.0, _thread.interrupt_main).start()
    t = time.monotonic()
    with pytest.raises(KeyboardInterrupt):
        barkeep.solve(rs, timeout=120)
    assert time.monotonic() - t < 30
