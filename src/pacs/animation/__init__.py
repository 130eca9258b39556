"""Animated runs drawn from the trace: the paper's Figs. 6 and 10–12 in motion.

:func:`animate_run` turns one trial's trace (:class:`~pacs.core.trace.Trial`,
simulated or live: one event schema) into a GIF (Pillow) or an MP4 (ffmpeg, if
installed). Each frame (:mod:`pacs.animation.frames`) shows

* the map, drawn by the domain's own drawing of :mod:`pacs.plotting` (the gate
  and doors worlds), or, for a domain without one, a generic map from the
  trace (start, every candidate seen, destination);
* the FSS of the latest planning step (open circles) and the candidates pruned
  since the episode began (grey crosses), the best subgoal (star) and, while
  the robot acts while planning, the consistent segment ``D_a*`` towards it;
* the robot, interpolated along its moves (a schematic corridor for a route leg
  longer than the straight line, as :mod:`pacs.plotting` draws it), its trail
  coloured by what the planner was doing, its speed (slower in Case 2a);
* the observations, numbered on the map, with ``M ± e`` per door or gate and
  their outcome in the side panel;
* the states that planning while acting prepares, with the level reached;
* a time bar with a planning and an acting lane and a cursor at the current
  time, so that planning and motion are seen overlapping in ``both`` mode.

Time is compressed where nothing but driving happens
(:class:`~pacs.animation.story.TimeWarp`): every interval in which the planner
works is shown at one common rate (so the robot's speed reads truly: Case 2a
visibly slower), the others on a logarithmic scale chosen so that planning gets
about :data:`~pacs.animation.story.PLANNING_SHARE` of the frames. The time bar
uses the same scale, and says so.
"""

from __future__ import annotations

import logging
import subprocess
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib import animation as mpl_animation
from matplotlib.figure import Figure
from PIL import Image

from pacs.animation.frames import DPI, Frames
from pacs.animation.story import Story, TimeWarp
from pacs.core.config import PlanningConfig
from pacs.core.files import atomic_path
from pacs.core.trace import Trial

log = logging.getLogger(__name__)

#: At most this many frames in one animation (bounds its time and size).
MAX_FRAMES = 400
#: Frames per second: default and bounds of ``--fps``.
DEFAULT_FPS = 10
MAX_FPS = 30
#: Playing time (s) of the run, then of the last frame held.
PLAYBACK_SECONDS = 12.0
HOLD_SECONDS = 1.5


def animation_formats() -> tuple[str, ...]:
    """Suffixes (without the dot) an animation can be written in here."""
    mp4 = mpl_animation.writers.is_available("ffmpeg")
    return ("gif", "mp4") if mp4 else ("gif",)


def check_animation_path(path: str | Path) -> None:
    """Refuse an animation path this machine cannot write, before anything is computed.

    Raises:
        ValueError: with a one-line reason (no or unknown suffix; ``.mp4`` without ffmpeg).
    """
    suffix = Path(path).suffix.lower().lstrip(".")
    if suffix == "mp4" and "mp4" not in animation_formats():
        raise ValueError(f"{path}: .mp4 needs ffmpeg, which is not installed (write a .gif)")
    if suffix not in ("gif", "mp4"):
        shown = f".{suffix}" if suffix else "no suffix"
        raise ValueError(f"{path}: unsupported animation format {shown} (one of .gif, .mp4)")


def frame_count(fps: int) -> int:
    """Frames of an animation at ``fps`` frames/s: the run, then the last frame held."""
    if not 1 <= fps <= MAX_FPS:
        raise ValueError(f"fps must be an integer in [1, {MAX_FPS}], got {fps}")
    return min(MAX_FRAMES, round(fps * (PLAYBACK_SECONDS + HOLD_SECONDS)))


def animate_run(
    trial: Trial,
    path: str | Path,
    scenario: Any = None,
    fps: int = DEFAULT_FPS,
    frames: int | None = None,
    planning: PlanningConfig | None = None,
    time_scale: float | None = None,
) -> int:
    """Animate ``trial`` from its trace to ``path`` (``.gif``, or ``.mp4`` with ffmpeg).

    Args:
        trial: the run (simulated or live).
        path: the output file; written whole or not at all.
        scenario: the run's scenario (its domain draws the map); ``None``: a generic map.
        fps: frames per second (1 to :data:`MAX_FPS`).
        frames: number of frames (default :func:`frame_count`; at most :data:`MAX_FRAMES`).
        planning: the run's planning configuration, named in the title.
        time_scale: a live run's robot seconds per wall second, named in the title.

    Returns:
        The number of frames rendered (a GIF merges identical consecutive ones).

    Raises:
        ValueError: a bad path, ``fps`` or ``frames``, or a trace with nothing to show.
    """
    check_animation_path(path)
    n = frame_count(fps) if frames is None else frames
    if not 2 <= n <= MAX_FRAMES:
        raise ValueError(f"frames must be in [2, {MAX_FRAMES}], got {n}")
    story = Story.of(trial)
    warp = TimeWarp.of(story)
    hold = min(round(fps * HOLD_SECONDS), n // 4)
    times = [float(t) for t in warp.frame_times(n, hold)]
    live = f", live (×{time_scale:g} robot s per wall s)" if time_scale is not None else ""
    fr = Frames(story, warp, trial, scenario, planning, live)
    out = Path(path)
    try:
        with atomic_path(out) as tmp:
            if out.suffix.lower() == ".mp4":
                _write_mp4(fr, times, tmp, fps)
            else:
                _write_gif(fr, times, tmp, fps)
    finally:
        plt.close(fr.fig)
    log.info("animated %d frames to %s", len(times), out)
    return len(times)


def _write_gif(fr: Frames, times: list[float], path: Path, fps: int) -> None:
    """Blit each frame over the static background; one palette (the first frame's) for all.

    The first frame shows every colour there is (the legend, the veiled time bar),
    so its adaptive palette serves every frame without dithering noise; Pillow then
    writes each frame as the rectangle that changed, in as few bits per pixel as the
    colours used need (``optimize``: five times smaller than 8 bits).
    """
    canvas = fr.fig.canvas
    for art in fr.dynamic:
        art.set_animated(True)
    canvas.draw()
    background = canvas.copy_from_bbox(fr.fig.bbox)  # type: ignore[attr-defined]

    def frame(t: float) -> Image.Image:
        canvas.restore_region(background)  # type: ignore[attr-defined]
        fr.draw(t)
        for art in fr.dynamic:
            fr.fig.draw_artist(art)
        rgba = np.asarray(canvas.buffer_rgba())  # type: ignore[attr-defined]
        return Image.fromarray(rgba[..., :3].copy())

    first = frame(times[0]).quantize(256, method=Image.Quantize.MEDIANCUT)

    def rest() -> Iterator[Image.Image]:
        for t in times[1:]:
            yield frame(t).quantize(palette=first, dither=Image.Dither.NONE)

    first.save(
        path, format="GIF", save_all=True, append_images=rest(), duration=round(1000 / fps),
        loop=0, optimize=True,
    )  # fmt: skip


def _write_mp4(fr: Frames, times: list[float], path: Path, fps: int) -> None:
    """Every frame drawn whole and piped to ffmpeg (matplotlib's writer).

    Raises:
        ValueError: ffmpeg failed (one line: its status and last line of output).
    """
    writer = mpl_animation.FFMpegWriter(fps=fps, codec="h264", extra_args=["-pix_fmt", "yuv420p"])
    quiet = logging.getLogger("matplotlib.animation")  # it logs ffmpeg's whole stderr
    level = quiet.level
    quiet.setLevel(logging.ERROR)
    try:
        with writer.saving(fr.fig, str(path), DPI):
            for t in times:
                fr.draw(t)
                writer.grab_frame()
    except subprocess.CalledProcessError as exc:
        said = (exc.stderr or exc.output or "").strip().splitlines()
        detail = f": {said[-1][:200]}" if said else ""
        raise ValueError(f"ffmpeg failed (exit status {exc.returncode}){detail}") from None
    except (BrokenPipeError, OSError) as exc:  # ffmpeg went away (or could not start)
        raise ValueError(f"ffmpeg failed: {exc.strerror or exc}") from None
    finally:
        quiet.setLevel(level)


def figure_at(
    trial: Trial, t: float, scenario: Any = None, planning: PlanningConfig | None = None
) -> Figure:
    """One frame of :func:`animate_run`: the run at time ``t`` (s), as a figure."""
    story = Story.of(trial)
    fr = Frames(story, TimeWarp.of(story), trial, scenario, planning, "")
    fr.draw(t)
    return fr.fig
