"""pacs — parallel scheduling of planning and action by planning-action consistency.

A reference implementation of J. Miura and Y. Shirai, "Parallel Scheduling of
Planning and Action of a Mobile Robot Based on Planning-Action Consistency".
See ``docs/model.md`` for the contract every quantity follows.
"""

from pacs.core.estimators import (
    ESTIMATORS,
    Estimator,
    Exhaustive,
    Learned,
    LearnedModel,
    Optimistic,
)
from pacs.gate.features import NodeFeatures, make_estimator
from pacs.gate.learning import learn_model
from pacs.gate.planner import Candidate, Planner, SearchSpace
from pacs.gate.scenario import (
    BUILTIN_SCENARIOS,
    GateWidth,
    PlannerConfig,
    Robot,
    Scenario,
    ScenarioError,
    Sensor,
    load_scenario,
    parse_scenario,
    scenario_to_toml,
)
from pacs.sensing import Belief, Outcomes, Status, classify, outcomes, posterior, predictive_cdf

__version__ = "0.1.0"

__all__ = [
    "BUILTIN_SCENARIOS",
    "ESTIMATORS",
    "Belief",
    "Candidate",
    "Estimator",
    "Exhaustive",
    "GateWidth",
    "Learned",
    "LearnedModel",
    "NodeFeatures",
    "Optimistic",
    "Outcomes",
    "Planner",
    "PlannerConfig",
    "Robot",
    "Scenario",
    "ScenarioError",
    "SearchSpace",
    "Sensor",
    "Status",
    "__version__",
    "classify",
    "learn_model",
    "load_scenario",
    "make_estimator",
    "outcomes",
    "parse_scenario",
    "posterior",
    "predictive_cdf",
    "scenario_to_toml",
]
