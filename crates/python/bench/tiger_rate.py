"""POMCP's search rate on Tiger, three ways, in one process: barkeep on the compiled model,
barkeep on Tiger written in Python (`barkeep.examples.Tiger`, the model's `step` called from
Rust), and pomdp_py's POMCP and POUCT on pomdp_py's own Tiger (`pomdp_py.problems.tiger`), all
with uniformly random rollouts, depth 20 (pomdp_py's max_depth), exploration 110 (Tiger's reward
range) and the same simulations per search, from the uniform belief, one search per seed.

Usage: python tiger_rate.py [SIMULATIONS] [SEARCHES]   (needs barkeep and pomdp-py installed)
Prints one JSON line per planner: simulations per wall second, mean and spread over searches.
"""

import json
import statistics
import sys
import time

import barkeep
import pomdp_py
from pomdp_py.problems.tiger.tiger_problem import TigerProblem

SIMS = int(sys.argv[1]) if len(sys.argv) > 1 else 2000
SEARCHES = int(sys.argv[2]) if len(sys.argv) > 2 else 10
DEPTH, EXPLORATION = 20, 110.0


def rate(name, make):
    """`make(seed)` builds a planner (not timed) and returns its search (timed)."""
    rates = []
    for seed in range(SEARCHES):
        search = make(seed)
        t = time.perf_counter()
        search()
        rates.append(SIMS / (time.perf_counter() - t))
    print(json.dumps({
        "planner": name,
        "simulations": SIMS,
        "searches": SEARCHES,
        "simulations_per_s": round(statistics.mean(rates)),
        "min": round(min(rates)),
        "max": round(max(rates)),
    }))


TIGER = barkeep.load("tiger")


def barkeep_compiled(seed):
    return barkeep.Pomcp(TIGER, simulations=SIMS, depth=DEPTH, exploration=EXPLORATION,
                         rollout="uniform", seed=seed).search


def barkeep_python(seed):
    return barkeep.Pomcp(barkeep.examples.Tiger(), simulations=SIMS, depth=DEPTH,
                         exploration=EXPLORATION, seed=seed).search


def pomdp_py_planner(cls):
    def make(seed):
        import random
        random.seed(seed)
        problem = TigerProblem.create("tiger-left", 0.5, 0.15)
        if cls is pomdp_py.POMCP:
            belief = pomdp_py.Particles.from_histogram(problem.agent.belief, num_particles=1000)
            problem.agent.set_belief(belief, prior=True)
        planner = cls(max_depth=DEPTH, discount_factor=0.95, num_sims=SIMS,
                      exploration_const=EXPLORATION,
                      rollout_policy=problem.agent.policy_model, show_progress=False)
        return lambda: planner.plan(problem.agent)
    return make


rate("barkeep POMCP, compiled Tiger", barkeep_compiled)
rate("barkeep POMCP, Tiger written in Python", barkeep_python)
rate("pomdp_py POMCP", pomdp_py_planner(pomdp_py.POMCP))
rate("pomdp_py POUCT", pomdp_py_planner(pomdp_py.POUCT))
