"""The motion as a film (``railcart animate``): rail, cart, rope and the swinging payload to scale,
with the time, the coupling torque and a torque trace with a moving cursor.

Lengths in m, one scale for both directions: the payload hangs at (x_payload, y_payload) below the
suspension point (q[4], 0) of the cart, as the FMU computes it (else from rope_length and q[6]).
The cart body, the wheels (radius r of the defaults) and the payload block are drawn sizes, not
model parameters. GIF through matplotlib.animation's PillowWriter; MP4 through its FFMpegWriter
where an ffmpeg is found (on PATH, else the one of the imageio-ffmpeg package).
"""

from __future__ import annotations

import math
import shutil
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from railcart import files
from railcart.cosim.presentation.plotting import DPI, figure
from railcart.cosim.results.result import Result

DEFAULT_SIZE = (960, 720)  # px
CART_LENGTH = 2.4  # m, drawn
CART_HEIGHT = 0.9  # m, drawn
PAYLOAD_SIDE = 1.0  # m, drawn (10 t of steel is about a 1.1 m cube)
TRAIL = 2.0  # s of payload path drawn behind it
MAX_FRAMES = 5000
KINDS = {".gif": "gif", ".mp4": "mp4"}


def kind_of(path: str | Path) -> str:
    """'gif' or 'mp4' from the extension; ValueError for another one, or for MP4 without ffmpeg."""
    suffix = Path(path).suffix.lower()
    if suffix not in KINDS:
        raise ValueError(f"{path}: unknown animation extension {suffix or '(none)'!r}; use .gif or .mp4")
    if KINDS[suffix] == "mp4" and ffmpeg() is None:
        raise ValueError(f"{path}: MP4 needs ffmpeg, and none was found (apt-get install ffmpeg, or "
                         "pip install imageio-ffmpeg); a .gif needs only pillow")
    return KINDS[suffix]


def ffmpeg() -> str | None:
    """An ffmpeg executable: on PATH, else imageio-ffmpeg's; None if there is none."""
    exe = shutil.which("ffmpeg")
    if exe:
        return exe
    try:
        import imageio_ffmpeg
    except ImportError:
        return None
    try:
        return imageio_ffmpeg.get_ffmpeg_exe()
    except RuntimeError:
        return None


def motion(res: Result) -> dict[str, np.ndarray | None]:
    """What the film shows, per row: t (s), cart position x (m), payload (px, py) relative to the
    rail, swing angle phi (rad), rope length l (m), coupling torque M (N·m, None if absent)."""
    missing = [n for n in ("time", "q[4]") if n not in res]
    if "x_payload" in res and "y_payload" in res:
        px, py = res["x_payload"], res["y_payload"]
        phi = res["q[6]"] if "q[6]" in res else np.arctan2(px - res["q[4]"], -py)
        length = res["rope_length"] if "rope_length" in res else np.hypot(px - res["q[4]"], py)
    elif "rope_length" in res and ("q[6]" in res or "swing_deg" in res):
        length = res["rope_length"]
        phi = res["q[6]"] if "q[6]" in res else np.radians(res["swing_deg"])
        px, py = None, -length * np.cos(phi)
        if not missing:
            px = res["q[4]"] + length * np.sin(phi)
    else:
        missing.append("x_payload and y_payload (or rope_length and q[6])")
    if missing:
        raise ValueError(f"{res.scenario_name}: the result has no {', '.join(missing)}: record them "
                         "(railcart simulate --outputs) to animate it")
    return {"t": res.time, "x": res["q[4]"], "px": px, "py": py, "phi": phi, "l": length,
            "M": res["M_coupling"] if "M_coupling" in res else None,
            "v": res["v_cart"] if "v_cart" in res else None}


def frame_times(t: np.ndarray, fps: float, speed: float, start: float | None,
                end: float | None) -> np.ndarray:
    """Times (s) of the frames: every speed/fps seconds of the run from start to end."""
    t0 = float(t[0]) if start is None else max(float(start), float(t[0]))
    t1 = float(t[-1]) if end is None else min(float(end), float(t[-1]))
    if not (math.isfinite(fps) and fps > 0 and math.isfinite(speed) and speed > 0):
        raise ValueError(f"fps = {fps!r} and speed = {speed!r} must be positive")
    if t1 < t0:
        raise ValueError(f"the time range {t0:g} .. {t1:g} s is empty (the result covers "
                         f"{float(t[0]):g} .. {float(t[-1]):g} s)")
    n = int(math.floor((t1 - t0) * fps / speed + 1e-9)) + 1
    if n > MAX_FRAMES:
        raise ValueError(f"{n} frames is more than {MAX_FRAMES}: lower --fps, raise --speed or shorten "
                         "the range (--start, --end)")
    return t0 + np.arange(n) * speed / fps


@dataclass
class Film:
    """The figure of a film and how to draw its frames: ``draw(k)`` sets frame k (time ``times[k]``
    in s); ``parts`` are the drawn artists by name (body, wheels, rope, block, trail, state)."""

    fig: Any
    times: np.ndarray
    draw: Callable[[int], None]
    parts: dict[str, Any]
    wheel_radius: float  # m; the suspension point is (q[4], wheel_radius)


def animate(res: Result, path: str | Path, fps: float = 20.0, speed: float = 1.0, start: float | None = None,
            end: float | None = None, size: tuple[int, int] = DEFAULT_SIZE, wheel_radius: float | None = None,
            log=print) -> Path:
    """Write the film of res to path (.gif or .mp4): fps frames per second of film, speed seconds
    of the run per second of film, from start to end (s); size in px."""
    from matplotlib import animation, rc_context

    path = Path(path)
    kind = kind_of(path)
    if kind == "mp4" and (size[0] % 2 or size[1] % 2):
        raise ValueError(f"size {size[0]}x{size[1]} px: MP4 (yuv420p) needs an even width and height")
    film = scene(res, fps, speed, start, end, size, wheel_radius)
    fig, times, draw = film.fig, film.times, film.draw
    log(f"rendering {len(times)} frames ({times[0]:g} .. {times[-1]:g} s at {speed:g} x, {fps:g} fps, "
        f"{size[0]}x{size[1]} px) into {path}")
    if kind == "gif":
        writer, rc = animation.PillowWriter(fps=fps), {}
    else:
        writer = animation.FFMpegWriter(fps=fps, codec="h264", extra_args=["-pix_fmt", "yuv420p"])
        rc = {"animation.ffmpeg_path": ffmpeg()}
    bar = _bar(len(times))
    try:  # the writer driven frame by frame: one drawing per frame (Animation.save draws each twice),
        # into a temporary file renamed onto path when complete (railcart.files)
        with rc_context(rc), files.replacing(path) as tmp, writer.saving(fig, tmp, DPI):
            for k in range(len(times)):
                draw(k)
                writer.grab_frame()
                if bar is not None:
                    bar.update(1)
    finally:
        if bar is not None:
            bar.close()
    return path


def scene(res: Result, fps: float = 20.0, speed: float = 1.0, start: float | None = None,
          end: float | None = None, size: tuple[int, int] = DEFAULT_SIZE,
          wheel_radius: float | None = None) -> Film:
    """The film's figure and frames (``animate`` writes them): lengths in m at one scale."""
    from matplotlib.patches import Circle, Polygon, Rectangle

    from railcart.physics.parameters import DEFAULTS

    m = motion(res)
    t = m["t"]
    times = frame_times(t, fps, speed, start, end)
    rows = np.clip(np.searchsorted(t, times + 1e-12, side="right") - 1, 0, len(t) - 1)
    r = DEFAULTS["r"] if wheel_radius is None else wheel_radius

    torque = m["M"] is not None
    fig, axes = figure(size, 2 if torque else 1, sharex=False,
                       gridspec_kw={"height_ratios": [3, 1]} if torque else None)
    ax = axes[0]
    # the view: the whole run's motion, one scale for x and y
    sel = slice(rows[0], rows[-1] + 1)
    x, px, py = m["x"][sel], m["px"][sel], m["py"][sel]
    half = max(CART_LENGTH, PAYLOAD_SIDE) / 2 + 0.5
    view = (min(x.min(), px.min()) - half, max(x.max(), px.max()) + half,
            r + py.min() - PAYLOAD_SIDE - 0.4, r + CART_HEIGHT + 0.6)
    ax.set_xlabel("position along the rail (m)")
    ax.set_ylabel("height above the rail (m)")
    ax.grid(True, alpha=0.25)
    fig.suptitle(f"{res.scenario_name}: cart, rope and payload to scale", fontsize=min(10.0, size[0] / 60))
    ax.axhline(0.0, color="0.25", linewidth=3.0, zorder=1)  # the rail (top of rail at y = 0)
    body = Rectangle((0, r), CART_LENGTH, CART_HEIGHT, facecolor="#4a7ab5", edgecolor="k", zorder=3)
    wheels = [Circle((0, r), r, facecolor="0.3", edgecolor="k", zorder=4) for _ in range(2)]
    block = Polygon(np.zeros((4, 2)), closed=True, facecolor="#c8873a", edgecolor="k", zorder=5)
    for patch in (body, *wheels, block):
        ax.add_patch(patch)
    (rope,) = ax.plot([], [], color="k", linewidth=1.2, zorder=2)
    (trail,) = ax.plot([], [], color="#c8873a", linewidth=0.8, alpha=0.6, zorder=2)
    # the state above the scene, two lines of about 75 characters that fit the width
    text = ax.set_title(" \n ", fontsize=min(9.0, 0.0135 * (size[0] - 40)), family="monospace")
    if torque:
        tax = axes[1]
        tax.plot(*_thin(t, m["M"], 4 * size[0]), color="C0", linewidth=0.8)
        tax.set_xlim(times[0], max(times[-1], times[0] + 1e-9))
        tax.set_xlabel("time (s)")
        tax.set_ylabel("coupling\ntorque (N·m)")
        tax.grid(True, alpha=0.3)
        cursor = tax.axvline(times[0], color="C3", linewidth=1.0)
        (dot,) = tax.plot([], [], "o", color="C3", markersize=4)

    _equal_scale(fig, ax, *view)

    def draw(k: int):
        i = rows[k]
        xc, phi, length = float(m["x"][i]), float(m["phi"][i]), float(m["l"][i])
        s = np.array([xc, r])  # suspension point: the middle of the body's underside
        p = np.array([float(m["px"][i]), r + float(m["py"][i])])
        body.set_x(xc - CART_LENGTH / 2)
        for w, dx in zip(wheels, (-0.35 * CART_LENGTH, 0.35 * CART_LENGTH)):
            w.center = (xc + dx, r)
        u = (s - p) / max(np.hypot(*(s - p)), 1e-12)  # from the payload up the rope
        n = np.array([u[1], -u[0]])
        h = PAYLOAD_SIDE / 2
        block.set_xy(np.array([p + h * (u + n), p + h * (u - n), p + h * (-u - n), p + h * (-u + n)]))
        top = p + h * u
        rope.set_data([s[0], top[0]], [s[1], top[1]])
        back = (t >= t[i] - TRAIL) & (t <= t[i])
        trail.set_data(m["px"][back], r + m["py"][back])
        first = f"t = {times[k]:7.3f} s    cart q[4] = {xc:8.3f} m"
        if m["v"] is not None:
            first += f"    speed = {float(m['v'][i]):7.3f} m/s"
        second = f"swing q[6] = {math.degrees(phi):6.2f} deg    rope l = {length:6.3f} m"
        if torque:
            M = float(m["M"][i])
            second += f"    M_coupling = {M:7.0f} N·m"
            cursor.set_xdata([times[k], times[k]])
            dot.set_data([times[k]], [M])
        text.set_text(first + "\n" + second)

    parts = {"body": body, "wheels": wheels, "rope": rope, "block": block, "trail": trail, "state": text}
    return Film(fig, times, draw, parts, r)


def _equal_scale(fig, ax, x0: float, x1: float, y0: float, y1: float) -> None:
    """Limits covering [x0, x1] x [y0, y1] with one scale for x and y in the axes' box as laid out
    (the layout is then frozen: the frames do not move it, and rendering them is cheaper)."""
    fig.canvas.draw()
    fig.set_layout_engine("none")
    box = ax.get_window_extent()
    ratio = box.height / box.width
    w, h = x1 - x0, y1 - y0
    if h / w > ratio:  # taller than the box: widen
        c, w = (x0 + x1) / 2, h / ratio
        x0, x1 = c - w / 2, c + w / 2
    else:  # wider: extend downwards (the rope side), keep the top
        y0 = y1 - w * ratio
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)


def _thin(t: np.ndarray, y: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """At most about n points of (t, y) keeping each bin's minimum and maximum (a trace as drawn)."""
    if len(t) <= n:
        return t, y
    k = int(math.ceil(len(t) / (n / 2)))
    m = len(t) // k * k
    tb, yb = t[:m].reshape(-1, k), y[:m].reshape(-1, k)
    lo, hi = yb.argmin(axis=1), yb.argmax(axis=1)
    first = np.minimum(lo, hi)
    second = np.maximum(lo, hi)
    rows = np.arange(len(tb))
    tt = np.column_stack([tb[rows, first], tb[rows, second]]).ravel()
    yy = np.column_stack([yb[rows, first], yb[rows, second]]).ravel()
    return np.r_[tt, t[m:]], np.r_[yy, y[m:]]


def _bar(n: int):
    """A progress bar on a terminal (stderr), else None."""
    from tqdm import tqdm

    bar = tqdm(total=n, desc="frames", unit="frame", disable=None)
    if bar.disable:
        bar.close()
        return None
    return bar
