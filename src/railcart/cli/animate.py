"""railcart animate: cart, rope and payload of a result file as GIF or MP4
(railcart.cosim.presentation.animation)."""

from __future__ import annotations

from pathlib import Path

from .common import overwrite_option, positive
from .plot import result_argument, size

NAME = "animate"


def add(sub) -> None:
    s = sub.add_parser(NAME, help="film of the motion of a result file (cart, rope, payload to scale; "
                                  "time and coupling torque), GIF or MP4")
    result_argument(s)
    s.add_argument("--output", "-o", help="film file: .gif (pillow) or .mp4 (needs ffmpeg) "
                                          "(default: <result without extension>.gif)")
    s.add_argument("--fps", type=positive, default=20.0, help="frames per second of film (default: 20)")
    s.add_argument("--speed", type=positive, default=1.0,
                   help="seconds of the run per second of film (default: 1, real time)")
    s.add_argument("--start", type=float, help="first time shown in s (default: the start of the result)")
    s.add_argument("--end", type=float, help="last time shown in s (default: the end of the result)")
    s.add_argument("--size", type=size, default=None, metavar="WxH",
                   help="frame size in pixels (default: 960x720)")
    overwrite_option(s)


def run(args) -> int:
    from railcart import files
    from railcart.cosim.presentation import animation
    from railcart.cosim.results import result

    out = Path(args.output) if args.output else Path(args.result).with_suffix(".gif")
    animation.kind_of(out)  # before reading anything: an unknown extension, MP4 without ffmpeg
    files.check_outputs([("film", out)], [("the result file being filmed", args.result)], args.overwrite,
                        {out: files.FILMS})
    res = result.read(args.result, args.format)
    path = animation.animate(res, out, fps=args.fps, speed=args.speed, start=args.start, end=args.end,
                             size=args.size or animation.DEFAULT_SIZE)
    print(f"wrote {path} ({path.stat().st_size / 1e3:.0f} kB)")
    return 0
