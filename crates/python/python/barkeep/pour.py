"""The pouring task: a robot pours from a glass whose fill is hidden into ``glasses`` receivers.

``evaluate(task, glasses, planner, ...)`` returns the figures ``barkeep pour --json`` prints for
the same arguments: mean error per receiver (% of its target) with its 95 % CI, the 95th
percentile and the worst, pours per episode and the objective. Planners: optimum,
perfect-sensor (references), prior, paper, greedy, pomcp, pomcpow, sarsop, rollout, pft. Tasks:
match-first, equal-split, fixed-serving. Seeds from 10**6 are reporting seeds, below are tuning
seeds (docs/pouring.md).
"""

from typing import Any, Dict, Optional

from ._barkeep import pour_evaluate as _pour_evaluate

__all__ = ["evaluate", "PLANNERS", "TASKS"]

PLANNERS = (
    "optimum",
    "perfect-sensor",
    "prior",
    "paper",
    "greedy",
    "pomcp",
    "pomcpow",
    "sarsop",
    "rollout",
    "pft",
    "greedy-dp",
    "pft-dp",
)
TASKS = ("match-first", "equal-split", "fixed-serving")


def evaluate(
    task: str = "equal-split",
    glasses: int = 2,
    planner: str = "greedy",
    episodes: int = 100,
    seed: int = 1_000_000,
    config: Optional[str] = None,
    noise_mm: Optional[float] = None,
    particles: int = 2000,
    simulations: Optional[int] = None,
    time_per_step: Optional[float] = None,
    plan_pour_cost: Optional[float] = None,
    sarsop_iterations: int = 200,
) -> Dict[str, Any]:
    """Runs ``planner`` on ``task`` with ``glasses`` receivers for ``episodes`` episodes from
    ``seed`` in the geometric world; the result is the dict ``barkeep pour --json`` prints."""
    return _pour_evaluate(
        task=task,
        glasses=glasses,
        planner=planner,
        episodes=episodes,
        seed=seed,
        config=config,
        noise_mm=noise_mm,
        particles=particles,
        simulations=simulations,
        time_per_step=time_per_step,
        plan_pour_cost=plan_pour_cost,
        sarsop_iterations=sarsop_iterations,
    )
