"""barkeep from Python, end to end on Tiger: solve offline, evaluate with a 95 % CI, follow the
policy on the exact belief, then plan online with POMCP on the tabular model and on a model
written in Python.

Run it after ``pip install ./crates/python``:

    python crates/python/examples/tiger.py [SECONDS]
"""

import sys

import barkeep


def main() -> None:
    seconds = float(sys.argv[1]) if len(sys.argv) > 1 else 2.0
    tiger = barkeep.load("tiger")
    print(
        f"Tiger: {tiger.n_states} states, {tiger.n_actions} actions "
        f"({', '.join(tiger.actions)}), discount {tiger.discount}"
    )

    # offline: the SARSOP-class solver, its bounds in the report
    policy = barkeep.solve(tiger, algo="sarsop", timeout=seconds)
    report = policy.report or {}
    print(
        f"SARSOP (at most {seconds:g} CPU-s): {len(policy)} alpha-vectors, bounds "
        f"[{report.get('lower_bound', float('nan')):.4f}, "
        f"{report.get('upper_bound', float('nan')):.4f}]"
    )
    r = barkeep.evaluate(tiger, policy, episodes=2000, seed=1)
    lo, hi = r["ci95"]
    print(f"  simulated: {r['mean']:.3f} [{lo:.3f}, {hi:.3f}] over {r['episodes']} episodes")

    # follow the policy for a few steps on the exact belief, the model sampling the world
    belief = tiger.initial_belief
    state = tiger.sample_initial(7)
    for t in range(4):
        a = policy.action(belief)
        state, o, reward, _ = tiger.step(state, a, 100 + t)
        print(
            f"  step {t}: {tiger.actions[a]:>10} -> hears {tiger.observations[o]}, "
            f"reward {reward:g}, P({tiger.states[0]}) {belief[0]:.3f} -> ",
            end="",
        )
        belief = barkeep.update_belief(tiger, belief, a, o)
        print(f"{belief[0]:.3f}")

    # online: POMCP on the tabular model (a Planner: search, then update with what was seen)
    planner = barkeep.Pomcp(tiger, simulations=5000, seed=3)
    a = planner.search()
    print(
        f"POMCP on the tabular model: first action {tiger.actions[a]} "
        f"({planner.last_search['simulations']} simulations)"
    )
    r = barkeep.evaluate_planner(tiger, "pomcp", episodes=20, seed=1, simulations=2000)
    lo, hi = r["ci95"]
    print(f"  over {r['episodes']} episodes: {r['mean']:.2f} [{lo:.2f}, {hi:.2f}]")

    # online: POMCP on a generative model written in Python (states and observations are strings)
    model = barkeep.examples.Tiger()
    planner = barkeep.Pomcp(model, simulations=3000, depth=20, exploration=110, seed=4)
    growls = 0
    while growls < 8:
        a = planner.search()
        if a != "listen":
            break
        growls += 1
        planner.update(a, "tiger-left")
    print(f"POMCP on a Python model: after {growls} growls on the left it chooses {a}")


if __name__ == "__main__":
    main()
