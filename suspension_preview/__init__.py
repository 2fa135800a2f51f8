"""suspension-preview: delay-aware stochastic optimal preview control of an active quarter car.

The method of Song & Xu (2013): precise-integration discretization of the plant and the cost,
augmentation with the past commands and the previewed road, then a discrete LQG (Kalman
predictor plus state feedback). A few calls cover the library::

    from suspension_preview import Scenario, design, analyze, passive, simulate
    d = design(Scenario())                # the paper's values
    loop = analyze(d, plant_delay=0.3)    # closed loop on a plant with another delay
    runs = simulate(d, road_seeds=range(100), noise_seeds=range(100))
"""

from .analysis import ClosedLoop, analyze, passive
from .cost import CostWeights
from .lqg import Design, design
from .errors import ParameterError, ScenarioError, SuspensionPreviewError
from .road import BumpRoad, MeasuredRoad, RandomRoad
from .scenario import ControllerSettings, NoiseSettings, RoadSettings, Scenario, load_scenario
from .simulate import Trajectories, simulate
from .vehicle import QuarterCar

__version__ = "0.1.0"

__all__ = [
    "BumpRoad", "ClosedLoop", "ControllerSettings", "CostWeights", "Design", "MeasuredRoad", "NoiseSettings",
    "ParameterError", "QuarterCar", "RandomRoad", "RoadSettings", "Scenario", "ScenarioError",
    "SuspensionPreviewError", "Trajectories", "analyze", "design", "load_scenario", "passive", "simulate",
]
