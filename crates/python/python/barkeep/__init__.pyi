from typing import Any, Sequence, Union

import numpy as np
import numpy.typing as npt

from . import examples as examples, pour as pour
from ._barkeep import (
    Model as Model,
    Particles as Particles,
    Planner as Planner,
    Policy as Policy,
    PythonPomcp as PythonPomcp,
    Random as Random,
    evaluate as evaluate,
    evaluate_planner as evaluate_planner,
    load as load,
    parse as parse,
    policy_from_alphas as policy_from_alphas,
    read_policy as read_policy,
    solve as solve,
)

__version__: str

def update_belief(
    model: Model, belief: Sequence[float], action: int, observation: int
) -> npt.NDArray[np.float64]: ...
def Pomcp(model: Any, **kwargs: Any) -> Union[Planner, PythonPomcp]: ...
def Pomcpow(model: Model, **kwargs: Any) -> Planner: ...
def Pft(model: Model, **kwargs: Any) -> Planner: ...
