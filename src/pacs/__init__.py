"""pacs — parallel scheduling of planning and action by planning-action consistency.

A reference implementation of J. Miura and Y. Shirai, "Parallel Scheduling of
Planning and Action of a Mobile Robot Based on Planning-Action Consistency".
See ``docs/model.md`` for the contract every quantity follows.

The public face: the runners (:func:`run_trial`, :func:`run_live`), the
protocols a domain implements (:class:`Domain`, :class:`AnytimePlanner`) and
their values, the domain registry (:func:`load_scenario`, :func:`make_domain`,
:func:`register`), :func:`check_domain`, and the gate world.
"""

from pacs.core.check import DomainCheckError, check_domain
from pacs.core.clocks import CLOCKS
from pacs.core.config import Clock, PlanningConfig
from pacs.core.estimators import ESTIMATORS, Estimator, LearnedModel
from pacs.core.geometry import Point, Segment
from pacs.core.live import run_live
from pacs.core.modes import MODES, PAPER_MODES, Mode
from pacs.core.motion import IDEAL, ROBOT_MODELS, Dynamics, robot_dynamics
from pacs.core.overlap import OverlapMotion, PreFss
from pacs.core.registry import (
    DomainSpec,
    OpeningBelief,
    Presentation,
    ScenarioCodec,
    SweptParameter,
    TruthSchema,
)
from pacs.core.resources import ResourceLimitError, ScenarioError
from pacs.core.robot import Robot as LiveRobot
from pacs.core.robot import SimulatedRobot
from pacs.core.scheduler import (
    CASES,
    Action,
    ActionKind,
    Agent,
    AnytimePlanner,
    Body,
    Case,
    Domain,
    Environment,
    Key,
    Observation,
    PlanningClock,
    Prediction,
)
from pacs.core.sim import TrialCache, run_trial
from pacs.core.trace import Trial, reduction
from pacs.domains import (
    builtin_scenarios,
    load_scenario,
    make_domain,
    parse_scenario,
    register,
    registered,
    scenario_to_toml,
)
from pacs.gate.domain import GateDomain
from pacs.gate.features import NodeFeatures, make_estimator
from pacs.gate.learning import learn_model
from pacs.gate.planner import Candidate, Planner
from pacs.gate.scenario import (
    BUILTIN_SCENARIOS,
    GateWidth,
    PlannerConfig,
    Robot,
    Scenario,
    Sensor,
)
from pacs.gate.search import SearchSpace
from pacs.sensing import Belief, Outcomes, Status, classify, outcomes, posterior, predictive_cdf

__version__ = "0.1.0"

__all__ = [
    "BUILTIN_SCENARIOS",
    "CASES",
    "CLOCKS",
    "ESTIMATORS",
    "IDEAL",
    "MODES",
    "PAPER_MODES",
    "ROBOT_MODELS",
    "Action",
    "ActionKind",
    "Agent",
    "AnytimePlanner",
    "Belief",
    "Body",
    "Candidate",
    "Case",
    "Clock",
    "Domain",
    "DomainCheckError",
    "DomainSpec",
    "Dynamics",
    "Environment",
    "Estimator",
    "GateDomain",
    "GateWidth",
    "Key",
    "LearnedModel",
    "LiveRobot",
    "Mode",
    "NodeFeatures",
    "Observation",
    "OpeningBelief",
    "Outcomes",
    "OverlapMotion",
    "Planner",
    "PlannerConfig",
    "PlanningClock",
    "PlanningConfig",
    "Point",
    "PreFss",
    "Prediction",
    "Presentation",
    "ResourceLimitError",
    "Robot",
    "Scenario",
    "ScenarioCodec",
    "ScenarioError",
    "SearchSpace",
    "Segment",
    "Sensor",
    "SimulatedRobot",
    "Status",
    "SweptParameter",
    "Trial",
    "TrialCache",
    "TruthSchema",
    "__version__",
    "builtin_scenarios",
    "check_domain",
    "classify",
    "learn_model",
    "load_scenario",
    "make_domain",
    "make_estimator",
    "outcomes",
    "parse_scenario",
    "posterior",
    "predictive_cdf",
    "reduction",
    "register",
    "registered",
    "robot_dynamics",
    "run_live",
    "run_trial",
    "scenario_to_toml",
]
