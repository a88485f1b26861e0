"""barkeep: POMDPs from Python.

Models (``load``, ``parse``, ``Model``), offline solvers (``solve`` -> ``Policy``), evaluation
with confidence intervals (``evaluate``, ``evaluate_planner``), exact and particle beliefs
(``update_belief``, ``Particles``), online planners on tabular models (``Pomcp``, ``Pomcpow``,
``Pft``) and on generative models written in Python (``Pomcp`` given any object with ``actions``,
``discount``, ``initial_state(rng)`` and ``step(state, action, rng)``), and the pouring task
(``barkeep.pour.evaluate``). The engine is Rust (the barkeep crates); long calls release the GIL
and stop on Ctrl-C with ``KeyboardInterrupt``.

>>> import barkeep
>>> tiger = barkeep.load("tiger")
>>> policy = barkeep.solve(tiger, algo="sarsop", timeout=5)
>>> round(policy.value(tiger.initial_belief), 2)
19.37
"""

from typing import Any, Sequence, Union

from . import _barkeep
from ._barkeep import (
    Model,
    Particles,
    Planner,
    Policy,
    PythonPomcp,
    Random,
    evaluate,
    evaluate_planner,
    load,
    parse,
    policy_from_alphas,
    read_policy,
    solve,
)
from . import examples, pour

__version__ = _barkeep.__version__

__all__ = [
    "Model",
    "Particles",
    "Planner",
    "Policy",
    "PythonPomcp",
    "Random",
    "Pft",
    "Pomcp",
    "Pomcpow",
    "evaluate",
    "examples",
    "evaluate_planner",
    "load",
    "parse",
    "policy_from_alphas",
    "pour",
    "read_policy",
    "solve",
    "update_belief",
]


def update_belief(model: Model, belief: Sequence[float], action: int, observation: int):
    """The exact Bayes update of ``belief`` (a list or NumPy array) after ``action`` and
    ``observation``, as a NumPy array. Raises ``ValueError`` for an observation the belief
    cannot produce."""
    return _barkeep.update_belief_exact(model, list(belief), action, observation)


def Pomcp(model: Any, **kwargs: Any) -> Union[Planner, PythonPomcp]:
    """POMCP (Silver & Veness 2010). On a ``Model``: ``Planner(model, "pomcp", ...)`` (keyword
    arguments: simulations, time_per_step, depth, exploration, particles, rollout, seed). On any
    other object, a generative model written in Python: ``PythonPomcp(model, ...)`` (keyword
    arguments: simulations, time_per_step, depth, exploration, particles, seed)."""
    if isinstance(model, Model):
        return Planner(model, "pomcp", **kwargs)
    return PythonPomcp(model, **kwargs)


def Pomcpow(model: Model, **kwargs: Any) -> Planner:
    """POMCPOW (Sunberg & Kochenderfer 2018) on a tabular model: ``Planner(model, "pomcpow",
    ...)``."""
    return Planner(model, "pomcpow", **kwargs)


def Pft(model: Model, **kwargs: Any) -> Planner:
    """PFT-DPW (Sunberg & Kochenderfer 2018) on a tabular model, exact beliefs in its nodes:
    ``Planner(model, "pft", ...)``."""
    return Planner(model, "pft", **kwargs)
