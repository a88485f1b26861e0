"""Generative models written in Python, for ``barkeep.Pomcp`` (``PythonPomcp``).

A model is any object with ``actions`` (a list), ``discount``, ``initial_state(rng)`` and
``step(state, action, rng) -> (next_state, observation, reward[, terminal])``; ``rng`` is a
``barkeep.Random`` (``random()``, ``randint(a, b)``, ``normal(mu, sigma)``, ``choice(seq)``)
seeded by the planner, so a search is reproducible for its seed. States and observations may be
any Python objects; observations are compared with ``==``.
"""

__all__ = ["Tiger"]


class Tiger:
    """Tiger (Kaelbling, Littman & Cassandra 1998) as pomdp_py's ``tiger_problem`` defines it:
    listening costs 1 and hears the tiger's side with probability 0.85; opening the treasure's
    door gives 10, the tiger's -100, and resets the tiger's side uniformly."""

    actions = ["listen", "open-left", "open-right"]
    discount = 0.95

    def __init__(self, noise: float = 0.15):
        self.noise = noise

    def initial_state(self, rng):
        return "tiger-left" if rng.random() < 0.5 else "tiger-right"

    def step(self, state, action, rng):
        if action == "listen":
            other = "tiger-right" if state == "tiger-left" else "tiger-left"
            heard = state if rng.random() >= self.noise else other
            return state, heard, -1.0
        reward = 10.0 if action != "open-" + state.split("-")[1] else -100.0
        next_state = "tiger-left" if rng.random() < 0.5 else "tiger-right"
        heard = next_state if rng.random() < 0.5 else (
            "tiger-right" if next_state == "tiger-left" else "tiger-left"
        )
        return next_state, heard, reward
