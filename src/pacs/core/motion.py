"""The robot that drives: time and position along a route under acceleration and turn limits.

Pure functions in the scenario's units (cm, s, rad). The robot is a
differential drive that **stops and turns on the spot at every corner**
(model §6.3): a route is a sequence of straight *legs*, each driven from rest
to rest — accelerating at ``a`` up to the speed ``v``, cruising, braking at
``a`` to stop exactly at the leg's end — after turning on the spot, from rest
to rest, through the angle between the robot's heading and the leg's
direction, at most at the turn rate ``ω`` with angular acceleration ``α``.
This is what the IR-SIM robot's controller does (:mod:`pacs.robots.control`),
and the ideal robot of the paper is its limit ``a, ω, α → ∞``, where every
formula below returns the paper's ``d / v`` bit for bit.

**A move from rest to rest** over a distance ``d`` at most at speed ``v`` with
acceleration (and braking) ``a`` takes the time-optimal trapezoidal profile

.. math::

    T(d) = \\begin{cases}
        d / v + v / a & d \\ge v^2 / a \\text{ (reaches } v\\text{)}\\\\
        2 \\sqrt{d / a} & \\text{otherwise (a triangle, peak } \\sqrt{a d}\\text{)}
    \\end{cases}

and the same formula in ``(θ, ω, α)`` is a turn through ``θ``. ``T`` is
increasing, concave and ``T(0) = 0``, hence subadditive:
``T(d₁ + d₂) ≤ T(d₁) + T(d₂)`` — a bound that charges a shorter distance, or
several legs as one, stays a lower bound (model §6.3).

Ruckig (time-optimal, jerk-limited, online) was considered for the profile and
not used: the model has no jerk limit, for which its profiles reduce to this
trapezoid; the planners evaluate ``T`` inside Numba kernels, which cannot call
it; and an independent implementation must reproduce times to 1e-9 s from a
formula it can write down.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from pacs.core.geometry import Point
from pacs.core.resources import ScenarioError, is_number

__all__ = [
    "DEFAULT_RAMP",
    "DEFAULT_TURN_ACCEL",
    "DEFAULT_TURN_RATE",
    "DYNAMICS_KEYS",
    "IDEAL",
    "ROBOT_MODELS",
    "Dynamics",
    "Pose",
    "Stop",
    "braking_distance",
    "heading_of",
    "limit_value",
    "limits_table",
    "profile_distance",
    "rest_to_rest",
    "robot_dynamics",
    "route_time",
    "stop_after",
    "turn_angle",
]


@dataclass(frozen=True, slots=True)
class Dynamics:
    """The limits of a robot's motion beyond its top speed (``inf``: no limit).

    Attributes:
        accel: linear acceleration and braking ``a`` (cm/s²).
        turn_rate: angular speed ``ω`` (rad/s).
        turn_accel: angular acceleration ``α`` (rad/s²).
    """

    accel: float = math.inf
    turn_rate: float = math.inf
    turn_accel: float = math.inf

    def __post_init__(self) -> None:
        """Refuse a limit that is not a positive number (``inf`` allowed, NaN not).

        Raises:
            ValueError: one line naming the limit.
        """
        for name in ("accel", "turn_rate", "turn_accel"):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and not isinstance(v, bool) and v > 0):
                raise ValueError(f"robot.{name} must be a positive number or inf, got {v!r}")

    @property
    def ideal(self) -> bool:
        """Whether this is the paper's robot: full speed at once, turns in no time."""
        return self.accel == self.turn_rate == self.turn_accel == math.inf

    def filled(self, other: Dynamics) -> Dynamics:
        """These limits, each one that is infinite (none) taken from ``other``."""
        return Dynamics(
            *(
                mine if mine != math.inf else theirs
                for mine, theirs in zip(
                    (self.accel, self.turn_rate, self.turn_accel),
                    (other.accel, other.turn_rate, other.turn_accel),
                    strict=True,
                )
            )
        )

    def straight(self, length: float, speed: float) -> float:
        """Time (s) of a leg of ``length`` (cm) from rest to rest at most at ``speed``."""
        return rest_to_rest(length, speed, self.accel)

    def turn(self, angle: float) -> float:
        """Time (s) of a turn on the spot through ``angle`` (rad, either sign)."""
        return rest_to_rest(abs(angle), self.turn_rate, self.turn_accel)


#: The paper's robot.
IDEAL = Dynamics()


@dataclass(frozen=True, slots=True)
class Pose:
    """Where the robot is (cm) and where it faces (rad, counter-clockwise from +x)."""

    x: float
    y: float
    heading: float

    @property
    def point(self) -> Point:
        return (self.x, self.y)


def rest_to_rest(distance: float, top: float, accel: float) -> float:
    """The time-optimal time (s) to cover ``distance`` from rest to rest.

    Args:
        distance: how far (cm, or rad for a turn); ``≤ 0`` takes no time.
        top: the speed limit (cm/s or rad/s); ``inf`` with a finite ``accel``
            leaves only the triangle.
        accel: the acceleration limit, braking alike; ``inf``: full speed at once.

    Returns:
        ``d / v`` when ``accel`` is infinite (exactly the ideal robot's),
        ``d / v + v / a`` when ``d ≥ v² / a``, else ``2·sqrt(d / a)``.
    """
    if distance <= 0.0:
        return 0.0
    if accel == math.inf:
        return distance / top
    if top != math.inf and distance >= top * top / accel:
        return distance / top + top / accel
    return 2.0 * math.sqrt(distance / accel)


def profile_distance(t: float, distance: float, top: float, accel: float) -> float:
    """How far (cm) a rest-to-rest move of ``distance`` has gone after ``t`` seconds.

    The inverse of :func:`rest_to_rest` along the profile: ``distance`` once
    ``t ≥ rest_to_rest(distance, top, accel)``, 0 for ``t ≤ 0``.
    """
    total = rest_to_rest(distance, top, accel)
    if t <= 0.0 or distance <= 0.0:
        return 0.0
    if t >= total:
        return distance
    if accel == math.inf:
        return top * t
    peak = min(top, math.sqrt(accel * distance))  # the profile's highest speed
    ramp = peak / accel  # time to reach it, and to brake from it
    if t <= ramp:
        return 0.5 * accel * t * t
    if t <= total - ramp:
        return 0.5 * peak * ramp + peak * (t - ramp)
    left = total - t
    return distance - 0.5 * accel * left * left


def braking_distance(speed: float, accel: float) -> float:
    """Distance (cm) to stop from ``speed`` (cm/s) braking at ``accel``: ``s² / (2a)``."""
    return 0.0 if accel == math.inf or speed <= 0.0 else speed * speed / (2.0 * accel)


def heading_of(a: Point, b: Point) -> float:
    """The direction (rad) from ``a`` to ``b``."""
    return math.atan2(b[1] - a[1], b[0] - a[0])


def turn_angle(heading: float, direction: float) -> float:
    """The smallest turn (rad, in ``[0, π]``) from ``heading`` to ``direction``."""
    return abs(_signed(heading, direction))


def _signed(heading: float, direction: float) -> float:
    """The turn (rad, in ``(−π, π]``) from ``heading`` to ``direction``, the short way.

    At exactly π it is counter-clockwise (model §6.3).
    """
    angle = math.atan2(math.sin(direction - heading), math.cos(direction - heading))
    return math.pi if angle == -math.pi else angle


def route_time(
    start: Pose, points: Sequence[Point], speed: float, dynamics: Dynamics = IDEAL
) -> tuple[float, Pose]:
    """Time (s) to drive through ``points`` from ``start``, stopping and turning at each.

    Each leg: a turn on the spot from the heading to the leg's direction, then
    the leg from rest to rest. A leg of length 0 turns nothing and takes no time.

    Returns:
        The time, and the pose at the end (facing the last leg's direction).
    """
    t, at, heading = 0.0, start.point, start.heading
    for p in points:
        d = math.dist(at, p)
        if d > 0.0:
            direction = heading_of(at, p)
            t += dynamics.turn(turn_angle(heading, direction)) + dynamics.straight(d, speed)
            at, heading = p, direction
    return t, Pose(at[0], at[1], heading)


#: The ``[robot]`` keys of a scenario file that set :class:`Dynamics` (absent: ``inf``).
DYNAMICS_KEYS = ("accel", "turn_rate", "turn_accel")
#: The largest finite limit a file may give; above it the robot is as good as ideal.
MAX_LIMIT = 1e12
#: The smallest limit a file may give (below it no trial ends in a bounded time).
MIN_LIMIT = 1e-6


def limit_value(where: str, value: Any) -> float:
    """A dynamics limit of a scenario file: a number in ``[MIN_LIMIT, MAX_LIMIT]`` or ``inf``.

    Raises:
        ScenarioError: one line naming ``where``.
    """
    if not is_number(value) or math.isnan(value):
        hint = " (write inf unquoted)" if str(value).strip().lower() in ("inf", "+inf") else ""
        raise ScenarioError(f"{where} must be a number or inf{hint}, got {str(value)[:40]!r}")
    x = float(value)
    if x != math.inf and not MIN_LIMIT <= x <= MAX_LIMIT:
        raise ScenarioError(f"{where} must be in [{MIN_LIMIT:g}, {MAX_LIMIT:g}] or inf, got {x:g}")
    return x


def limits_table(dynamics: Dynamics) -> dict[str, float]:
    """The finite limits of ``dynamics`` as ``[robot]`` keys (the ideal robot writes none)."""
    return {k: getattr(dynamics, k) for k in DYNAMICS_KEYS if getattr(dynamics, k) != math.inf}


#: The robots ``pacs run``, ``table1`` and ``sweep`` simulate (``--robot``).
ROBOT_MODELS = ("ideal", "dynamic")
#: ``--robot dynamic``'s limits where a scenario gives none: IR-SIM's robot (docs/robots.md):
#: full speed in ``DEFAULT_RAMP`` seconds (``a = v / DEFAULT_RAMP``), ...
DEFAULT_RAMP = 0.5
#: ... turning at most at ``DEFAULT_TURN_RATE`` rad/s, ...
DEFAULT_TURN_RATE = 1.0
#: ... accelerating its turns at most at ``DEFAULT_TURN_ACCEL`` rad/s².
DEFAULT_TURN_ACCEL = 2.0


def robot_dynamics(model: str | Dynamics, given: Dynamics, speed: float) -> Dynamics:
    """The limits ``--robot model`` simulates for a robot of top ``speed`` (cm/s).

    Args:
        model: ``"ideal"`` (none: the paper's robot) or ``"dynamic"`` (``given``'s
            finite limits, IR-SIM's defaults for the others); or the limits
            themselves (a robot's own, :attr:`pacs.robots.registry.RobotSpec.limits`).
        given: the scenario's limits.
        speed: the scenario's top speed (cm/s).

    Raises:
        ValueError: another model (one line).
    """
    if isinstance(model, Dynamics):
        return model
    if model == "ideal":
        return IDEAL
    if model != "dynamic":
        raise ValueError(f"robot model must be one of {', '.join(ROBOT_MODELS)}, got {model!r}")
    return given.filled(Dynamics(speed / DEFAULT_RAMP, DEFAULT_TURN_RATE, DEFAULT_TURN_ACCEL))


def _speed_at(t: float, distance: float, top: float, accel: float) -> float:
    """The speed of a rest-to-rest move of ``distance`` at its time ``t`` (model §6.3)."""
    total = rest_to_rest(distance, top, accel)
    if t <= 0.0 or t >= total:
        return 0.0
    peak = min(top, math.sqrt(accel * distance))
    return min(accel * t, peak, accel * (total - t))


@dataclass(frozen=True, slots=True)
class Stop:
    """A move cut short: where the robot comes to rest, and when.

    Attributes:
        pose: where it is at rest.
        moving: how long it turned or drove before the cut (s), at most the cut's time.
        braking: how long it then took to come to rest (s).
        travelled: how far it drove (cm).
    """

    pose: Pose
    moving: float
    braking: float
    travelled: float


def stop_after(
    start: Pose, target: Point, length: float, speed: float, dynamics: Dynamics, t: float
) -> Stop:
    """A move towards ``target`` over ``length`` (cm) at most at ``speed``, told to stop at ``t``.

    The move (model §6.3) turns on the spot to face ``target``, then drives
    ``length`` from rest to rest. Told to stop ``t`` seconds in, it brakes at
    once at the limit of its phase — the turn at ``turn_accel``, the straight at
    ``accel`` — and comes to rest: never beyond ``length`` along the line, since
    the rest-to-rest profile can always stop by its end. A move that has ended by
    ``t`` is at its end.
    """
    d = min(length, math.dist(start.point, target))
    if d <= 0.0:
        return Stop(start, 0.0, 0.0, 0.0)
    direction = heading_of(start.point, target)
    angle = _signed(start.heading, direction)
    rate, spin = dynamics.turn_rate, dynamics.turn_accel
    turning = dynamics.turn(angle)
    if t < turning:  # cut in the turn: the heading goes on by what braking the turn takes
        u = _speed_at(t, abs(angle), rate, spin)
        done = profile_distance(t, abs(angle), rate, spin) + braking_distance(u, spin)
        heading = start.heading + math.copysign(min(done, abs(angle)), angle)
        braking = 0.0 if spin == math.inf else u / spin
        return Stop(Pose(start.x, start.y, heading), t, braking, 0.0)
    total = rest_to_rest(d, speed, dynamics.accel)
    tau = t - turning
    if tau >= total:
        s, braking, moving = d, 0.0, turning + total
    else:
        u = _speed_at(tau, d, speed, dynamics.accel)
        s = min(
            d, profile_distance(tau, d, speed, dynamics.accel) + braking_distance(u, dynamics.accel)
        )
        braking = 0.0 if dynamics.accel == math.inf else u / dynamics.accel
        moving = t
    f = s / math.dist(start.point, target)
    end = Pose(start.x + f * (target[0] - start.x), start.y + f * (target[1] - start.y), direction)
    return Stop(end, moving, braking, s)


# -- keeping moving between planning steps (model §6.3, --keep-moving) ------------------


def glide_time(u0: float, length: float, cap: float, accel: float) -> float:
    """Time (s) from speed ``u0`` (cm/s) to rest ``length`` (cm) ahead, at most at ``cap``.

    The robot speeds up to (or slows down to) its peak ``p``, cruises, and brakes
    at ``accel`` to stop at ``length``: ``p = min(cap, sqrt(a·L + u0²/2))`` when
    ``u0 ≤ cap``, else ``cap``. ``length`` below the braking distance
    ``u0²/(2a)`` is taken as that distance (the robot cannot stop sooner).
    """
    return _glide(u0, length, cap, accel)[-1]


def _glide(u0: float, length: float, cap: float, a: float) -> tuple[float, ...]:
    """``(p, sign, t1, d1, t2, d2, t3, total)`` of a glide (see :func:`glide_time`)."""
    if a == math.inf:
        t2 = length / cap if cap > 0.0 else 0.0
        return (cap, 1.0, 0.0, 0.0, t2, length, 0.0, t2)
    length = max(length, u0 * u0 / (2.0 * a))
    if u0 <= cap:
        p, sign = min(cap, math.sqrt(a * length + u0 * u0 / 2.0)), 1.0
    else:
        p, sign = cap, -1.0
    t1, d1 = abs(p - u0) / a, abs(p * p - u0 * u0) / (2.0 * a)
    t3, d3 = p / a, p * p / (2.0 * a)
    d2 = max(0.0, length - d1 - d3)
    t2 = d2 / p if p > 0.0 else 0.0
    return (p, sign, t1, d1, t2, d2, t3, t1 + t2 + t3)


def glide_state(
    t: float, u0: float, length: float, cap: float, accel: float
) -> tuple[float, float]:
    """How far (cm) a glide (:func:`glide_time`) has gone after ``t`` s, and its speed (cm/s)."""
    p, sign, t1, d1, t2, d2, _, total = _glide(u0, length, cap, accel)
    if accel == math.inf:
        return (min(cap * t, d2), cap if t < total else 0.0) if t > 0.0 else (0.0, u0)
    if t <= 0.0:
        return 0.0, u0
    if t < t1:
        return u0 * t + sign * accel * t * t / 2.0, u0 + sign * accel * t
    if t < t1 + t2:
        return d1 + p * (t - t1), p
    if t < total:
        tau = t - t1 - t2
        return d1 + d2 + p * tau - accel * tau * tau / 2.0, p - accel * tau
    return d1 + d2 + p * p / (2.0 * accel), 0.0


@dataclass(frozen=True, slots=True)
class Moving:
    """A robot that may be driving or turning on the spot.

    Attributes:
        pose: where it is and faces.
        speed: its speed along its heading (cm/s).
        spin: its turn rate (rad/s, ≥ 0) towards ``facing``, turning on the spot.
        facing: the heading (rad) its turn ends at (``None``: not turning).
    """

    pose: Pose
    speed: float = 0.0
    spin: float = 0.0
    facing: float | None = None

    def stopping_point(self, accel: float) -> Point:
        """Where it comes to rest braking at once at ``accel``: ``x + (u²/2a)·(cos h, sin h)``."""
        b = braking_distance(self.speed, accel)
        p = self.pose
        return (p.x + b * math.cos(p.heading), p.y + b * math.sin(p.heading))


#: A command within this angle (rad) of the heading goes on without braking (model §6.2).
SAME_HEADING = 1e-3


@dataclass(frozen=True, slots=True)
class Ride:
    """Where a command leaves a moving robot after some time.

    Attributes:
        state: the robot then (driving or turning on, unless the command has ended).
        moving: how long of that time it turned or drove (s).
        total: how long the whole command takes (s), at rest at its end.
    """

    state: Moving
    moving: float
    total: float


def ride(
    start: Moving, target: Point | None, length: float, speed: float, dyn: Dynamics, t: float
) -> Ride:
    """A command from a robot that may be moving, ``t`` seconds on (model §6.3, keep moving).

    The command is to drive ``length`` (cm) from the robot's stopping point ``z0``
    towards ``target`` at most at ``speed``, and stop there; ``target`` ``None``
    (or nothing to drive) is to brake to ``z0``. A robot moving within
    :data:`SAME_HEADING` of the direction ``z0 → target`` goes on without braking
    (a glide over ``|x z0|`` plus the length); otherwise it brakes to ``z0``,
    turns there on the spot and drives from rest. Unlike :func:`stop_after` the
    robot is not braked at ``t``: the next command takes it from where it is,
    driving or turning (:func:`_turning`).
    """
    a, x, h, u = dyn.accel, start.pose.point, start.pose.heading, start.speed
    if start.facing is not None:
        return _turning(start, target, length, speed, dyn, t)
    z0 = start.stopping_point(a)
    ahead = 0.0 if target is None else min(length, math.dist(z0, target))
    if ahead <= 0.0 or speed <= 0.0:  # brake to z0
        return _along(start, braking_distance(u, a), 0.0, a, t)
    assert target is not None
    direction = heading_of(z0, target)
    if u > 0.0 and turn_angle(h, direction) <= SAME_HEADING:
        return _along(start, math.dist(x, z0) + ahead, speed, a, t)
    brake = 0.0 if a == math.inf or u <= 0.0 else u / a
    at_rest = Moving(Pose(z0[0], z0[1], h))
    if t < brake:
        r = _along(start, braking_distance(u, a), 0.0, a, t)
        rest = stop_after(at_rest.pose, target, ahead, speed, dyn, math.inf)
        return Ride(r.state, t, brake + rest.moving)
    turning = dyn.turn(turn_angle(h, direction))
    total = brake + stop_after(at_rest.pose, target, ahead, speed, dyn, math.inf).moving
    if t - brake < turning:  # in the turn: it goes on turning towards the target
        angle = _signed(h, direction)
        done, spin = glide_state(t - brake, 0.0, abs(angle), dyn.turn_rate, dyn.turn_accel)
        pose = Pose(z0[0], z0[1], h + math.copysign(done, angle))
        return Ride(Moving(pose, 0.0, spin, h + angle), min(t, total), total)
    s, w = glide_state(t - brake - turning, 0.0, ahead, speed, a)
    f = s / math.dist(z0, target)
    end = Pose(z0[0] + f * (target[0] - z0[0]), z0[1] + f * (target[1] - z0[1]), direction)
    return Ride(Moving(end, w), min(t, total), total)


def _turning(
    start: Moving, target: Point | None, length: float, speed: float, dyn: Dynamics, t: float
) -> Ride:
    """:func:`ride` from a robot turning on the spot towards ``start.facing``.

    A command towards ``facing`` (within :data:`SAME_HEADING`), or one to stay
    (``length`` 0 or no target: a decision being taken), lets the turn run on
    to ``facing`` and then drives from rest; any other brakes the turn first
    (``spin / α`` s) and starts a new command from rest where it stops.
    """
    assert start.facing is not None
    x, h, w0 = start.pose.point, start.pose.heading, start.spin
    rate, spin_accel = dyn.turn_rate, dyn.turn_accel
    ahead = 0.0 if target is None else min(length, math.dist(x, target))
    goes_on = ahead <= 0.0 or speed <= 0.0
    if not goes_on:
        assert target is not None
        goes_on = turn_angle(heading_of(x, target), start.facing) <= SAME_HEADING
    if goes_on:
        angle = _signed(h, start.facing)
        turn = glide_time(w0, abs(angle), rate, spin_accel)
        straight = dyn.straight(ahead, speed) if ahead > 0.0 else 0.0
        total = turn + straight
        if t < turn:
            done, w = glide_state(t, w0, abs(angle), rate, spin_accel)
            pose = Pose(x[0], x[1], h + math.copysign(done, angle))
            return Ride(Moving(pose, 0.0, w, start.facing), t, total)
        facing = Pose(x[0], x[1], start.facing)
        if ahead <= 0.0:
            return Ride(Moving(facing), turn, turn)
        assert target is not None
        s, u = glide_state(t - turn, 0.0, ahead, speed, dyn.accel)
        f = s / math.dist(x, target)
        end = Pose(x[0] + f * (target[0] - x[0]), x[1] + f * (target[1] - x[1]), start.facing)
        return Ride(Moving(end, u), min(t, total), total)
    sign = math.copysign(1.0, _signed(h, start.facing))
    stop = braking_distance(w0, spin_accel)
    brake = 0.0 if spin_accel == math.inf else w0 / spin_accel
    rest = Moving(Pose(x[0], x[1], h + sign * stop))
    total = brake + ride(rest, target, length, speed, dyn, math.inf).total
    if t < brake:
        done, w = glide_state(t, w0, stop, 0.0, spin_accel)
        pose = Pose(x[0], x[1], h + sign * done)
        return Ride(Moving(pose, 0.0, w, h + sign * stop), t, total)
    after = ride(rest, target, length, speed, dyn, t - brake)
    return Ride(after.state, brake + after.moving, total)


def _along(start: Moving, length: float, cap: float, a: float, t: float) -> Ride:
    """A glide along the heading from ``start`` over ``length``, ``t`` seconds on."""
    p = start.pose
    s, w = glide_state(t, start.speed, length, cap, a)
    total = glide_time(start.speed, length, cap, a)
    end = Pose(p.x + s * math.cos(p.heading), p.y + s * math.sin(p.heading), p.heading)
    return Ride(Moving(end, w), min(t, total), total)
