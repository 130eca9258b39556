"""Robots other than the core's ideal one: a differential-drive robot in IR-SIM.

:mod:`pacs.robots.control` is pure: the stop-at-target controller (speed and
acceleration limits, discrete steps), the pose-versus-segment check and the
paths the robot drives after a decision. :mod:`pacs.robots.irsim` is the shell:
the IR-SIM world built from a domain's :class:`~pacs.core.scene.Scene` and the
robot implementing :class:`pacs.core.robot.Robot` (and its hooks) on it;
:mod:`pacs.robots.executor` the observer on the core's one live executor that
checks every planning step's poses against its consistent segment and ends a
run that touches a wall as failed (``docs/robots.md``). :mod:`pacs.robots.registry`
is where robots are a factory and their observers, built-in or plug-in.
"""
