"""The two-passages world: where things are, and what a reading of the passages means.

The robot drives from :data:`START` to :data:`GOAL` through a wall with two
passages (:data:`PASSAGES`), each open or blocked. It does not know which: it
believes each open with some probability, reads the passages from one of the
observation points (:data:`POINTS`), and may at any time take the fallback
route round the wall instead, which is always open but long. Every length is in
cm, every time in s.

The sensor is categorical: it reads each passage as ``"open"`` or ``"closed"``,
wrongly with a probability that grows with the distance to the passage (the
scenario's :meth:`~pacs_passages.scenario.PassagesScenario.false_reading_at`).
Within :data:`NEAR` it is never wrong, so a look from a passage's door decides it.
"""

from __future__ import annotations

import itertools
import math

from pacs import Point

OPEN, CLOSED = "open", "closed"
#: The passages: name and centre (cm), in the order of beliefs, truths and readings.
PASSAGES: tuple[tuple[str, Point], ...] = (("left", (-150.0, 400.0)), ("right", (150.0, 400.0)))
#: The route that is always open, round the end of the wall.
FALLBACK = "fallback"
#: Every route to the goal: through a passage, or the fallback.
ROUTES = (*(name for name, _ in PASSAGES), FALLBACK)
START, GOAL = (0.0, 0.0), (0.0, 700.0)
#: Where the fallback route leaves the hall, and its length from there to the goal (cm).
ENTRANCE, FALLBACK_LENGTH = (500.0, 0.0), 1500.0
PASSAGE_WIDTH, ROBOT_WIDTH = 90.0, 50.0  # cm
OBSERVATION_TIME = 2.0  # s
#: Within this distance (cm) of a passage the sensor reads it as it is.
NEAR = 50.0
#: The observation points (cm): the last two are in front of the passages' doors.
POINTS: tuple[tuple[str, Point], ...] = (
    ("hall", (0.0, 150.0)),
    ("left approach", (-150.0, 220.0)),
    ("right approach", (150.0, 220.0)),
    ("left door", (-150.0, 360.0)),
    ("right door", (150.0, 360.0)),
)
#: The point in front of each passage, where a look decides it.
DOORS: tuple[Point, ...] = (POINTS[3][1], POINTS[4][1])

#: A belief: the probability that each passage is open, in the order of :data:`PASSAGES`.
Belief = tuple[float, ...]
#: The hidden truth: whether each passage is open.
Truth = tuple[bool, ...]
#: A measurement: the reading of each passage, ``"open"`` or ``"closed"``.
Readings = tuple[str, ...]
#: Every joint reading of the passages, in a fixed order.
READINGS: tuple[Readings, ...] = tuple(itertools.product((OPEN, CLOSED), repeat=len(PASSAGES)))


def likelihood(p_open: float, reading: str, q: float) -> float:
    """The probability of ``reading`` a passage open with probability ``p_open``.

    Args:
        p_open: the belief that the passage is open.
        reading: ``"open"`` or ``"closed"``.
        q: the probability that the reading is false.
    """
    read_open = p_open * (1.0 - q) + (1.0 - p_open) * q
    return read_open if reading == OPEN else 1.0 - read_open


def joint_likelihood(belief: Belief, readings: Readings, qs: tuple[float, ...]) -> float:
    """The probability of ``readings`` of all passages (each read independently)."""
    return math.prod(likelihood(p, r, q) for p, r, q in zip(belief, readings, qs, strict=True))


def update(belief: Belief, readings: Readings, qs: tuple[float, ...]) -> Belief:
    """The belief after ``readings``, each false with probability ``qs[i]`` (Bayes' rule).

    A reading that cannot happen under the belief (``"open"`` of a passage known
    closed, read by a sensor that is never wrong) leaves that passage's belief as it is.
    """
    out = []
    for p, r, q in zip(belief, readings, qs, strict=True):
        total = likelihood(p, r, q)
        hit = p * (1.0 - q) if r == OPEN else p * q
        out.append(p if total == 0.0 else hit / total)
    return tuple(out)


def route_length(at: Point, route: str) -> float:
    """The length (cm) of ``route`` from ``at`` to the goal."""
    if route == FALLBACK:
        return math.dist(at, ENTRANCE) + FALLBACK_LENGTH
    centre = dict(PASSAGES)[route]
    return math.dist(at, centre) + math.dist(centre, GOAL)


def decided_route(belief: Belief, at: Point) -> str | None:
    """The route a belief decides at ``at``, or ``None`` while it decides none.

    The shortest way through a passage known open; the fallback once every passage
    is known closed.
    """
    known_open = [name for (name, _), p in zip(PASSAGES, belief, strict=True) if p == 1.0]
    if known_open:
        return min(known_open, key=lambda r: route_length(at, r))
    return FALLBACK if all(p == 0.0 for p in belief) else None
