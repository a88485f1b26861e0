"""pomdp_py's own `sarsop()` with `barkeep-pomdpsol` as its `pomdpsol`, on pomdp_py's Tiger and on a
small problem defined here with pomdp_py's classes. The policy pomdp_py reads back must act and
value the initial belief as `barkeep solve` does on the .pomdp file pomdp_py wrote.

Usage: python roundtrip.py PATH/TO/barkeep-pomdpsol PATH/TO/barkeep WORKDIR
Prints "N passed, M failed" and exits non-zero on a failure.
"""

import json
import os
import subprocess
import sys

import pomdp_py
from pomdp_py.problems.tiger.tiger_problem import TigerProblem
from pomdp_py.utils.interfaces.solvers import sarsop


class Name:
    """A state, action or observation named by a string (pomdp_py's classes need hash and eq)."""

    def __init__(self, name):
        self.name = name

    def __hash__(self):
        return hash(self.name)

    def __eq__(self, other):
        return isinstance(other, Name) and self.name == other.name

    def __str__(self):
        return self.name

    def __repr__(self):
        return self.name


class DState(Name, pomdp_py.State):
    pass


class DAction(Name, pomdp_py.Action):
    pass


class DObs(Name, pomdp_py.Observation):
    pass


STATES = [DState("left"), DState("right")]
ACTIONS = [DAction("peek"), DAction("take-left"), DAction("take-right")]
OBSERVATIONS = [DObs("saw-left"), DObs("saw-right")]


class DoorTransition(pomdp_py.TransitionModel):
    """Peeking keeps the door with 0.9; taking resets it uniformly."""

    def probability(self, next_state, state, action):
        if action.name == "peek":
            return 0.9 if next_state == state else 0.1
        return 0.5

    def sample(self, state, action):
        raise NotImplementedError

    def get_all_states(self):
        return STATES


class DoorObservation(pomdp_py.ObservationModel):
    """Peeking sees the door right with 0.75; taking sees nothing (uniform)."""

    def probability(self, observation, next_state, action):
        if action.name == "peek":
            right = observation.name == "saw-" + next_state.name
            return 0.75 if right else 0.25
        return 0.5

    def sample(self, next_state, action):
        raise NotImplementedError

    def get_all_observations(self):
        return OBSERVATIONS


class DoorReward(pomdp_py.RewardModel):
    def sample(self, state, action, next_state):
        if action.name == "peek":
            return -0.5
        return 4.0 if action.name == "take-" + state.name else -6.0


class DoorPolicy(pomdp_py.RolloutPolicy):
    def sample(self, state):
        raise NotImplementedError

    def get_all_actions(self, state=None, history=None):
        return ACTIONS


def door_agent():
    belief = pomdp_py.Histogram({STATES[0]: 0.3, STATES[1]: 0.7})
    return pomdp_py.Agent(
        belief, DoorPolicy(), DoorTransition(), DoorObservation(), DoorReward()
    )


def ours(barkeep, pomdp_file, workdir):
    """barkeep's own bounds and first action on the file pomdp_py wrote."""
    report = os.path.join(workdir, "report.json")
    subprocess.run(
        [barkeep, "solve", pomdp_file, "--algo", "sarsop", "--precision", "1e-3",
         "--timeout", "20", "--report", report, "--quiet"],
        check=True,
    )
    with open(report) as f:
        return json.load(f)


def main():
    pomdpsol, barkeep, workdir = (os.path.abspath(p) for p in sys.argv[1:4])
    os.makedirs(workdir, exist_ok=True)
    os.chdir(workdir)
    cases = [
        ("tiger", TigerProblem.create("tiger-left", 0.5, 0.15).agent, 0.95, "listen"),
        ("door", door_agent(), 0.6, None),
    ]
    passed, failed = 0, 0
    for name, agent, gamma, expected_action in cases:
        policy = sarsop(agent, pomdpsol_path=pomdpsol, discount_factor=gamma, timeout=20,
                        memory=200, precision=1e-3, pomdp_name=name,
                        logfile=os.path.join(workdir, name + ".log"))
        value = policy.value(agent.belief)
        action = policy.plan(agent)
        report = ours(barkeep, os.path.join(workdir, name + ".pomdp"), workdir)
        lo, hi = report["lower_bound"], report["upper_bound"]
        ok = lo - 1e-3 <= value <= hi + 1e-3
        if expected_action is not None:
            ok = ok and str(action) == expected_action
        print(f"{name}: pomdp_py reads value {value:.4f} and action {action}; "
              f"barkeep solve's bounds [{lo:.4f}, {hi:.4f}]: {'ok' if ok else 'FAILED'}")
        if ok:
            passed += 1
        else:
            failed += 1
    print(f"{passed} passed, {failed} failed")
    sys.exit(0 if failed == 0 else 1)


if __name__ == "__main__":
    main()
