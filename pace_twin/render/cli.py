"""``pace-twin render``: an evaluation video of one twin episode (or two policies side by side)."""

from __future__ import annotations

import argparse
import json
import sys

from pace_twin.cli_options import add_data, add_json, add_no_progress, add_out, add_seed, dataset_kwargs, write_json


def parse_size(text: str) -> tuple[int, int]:
    """``"640x480"`` -> ``(640, 480)``; ValueError naming ``--size`` otherwise."""
    try:
        width, height = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise ValueError(f"--size {text!r}: expected WIDTHxHEIGHT in pixels, e.g. 640x480") from None
    from pace_twin.view.renderer import MAX_SIZE

    if not (16 <= width <= MAX_SIZE and 16 <= height <= MAX_SIZE):
        raise ValueError(f"--size {text!r}: expected 16 to {MAX_SIZE} pixels a side")
    return width, height


def add_commands(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "render",
        help="render a twin episode to MP4 with the progress HUD",
        description="Render a twin episode off-screen (EGL, OSMesa fallback) to an MP4 file with the "
        "progress HUD; writes a contact sheet (.png) and a manifest (.json) beside it.",
    )
    p.add_argument("--policy", required=True,
                   help="policy name (explicit, no-phase, pace-eu, pace, oracle, an entry point), module:attr or a "
                        "trained policy folder")
    p.add_argument("--estimator", default=None, metavar="NAME",
                   help="the progress estimator the policy is fed (name, entry point or module:attr, optionally "
                        "NAME:key=value,...; default: the policy's own); the HUD names it")
    add_seed(p, "episode seed (default 0)")
    p.add_argument("--camera", default="overview", help="camera: overview, shoulder or assembly (default overview)")
    p.add_argument("--fps", type=float, default=30.0, help="frames per second of video and of simulated time")
    p.add_argument("--size", default="640x480", help="WIDTHxHEIGHT of one episode's picture (default 640x480)")
    p.add_argument("--compare", default=None, metavar="NAME2", help="a second policy, side by side, same seed")
    p.add_argument("--seconds", type=float, default=None, help="simulated seconds to render (default: whole episode)")
    p.add_argument("--shadows", action=argparse.BooleanOptionalAction, default=False, help="cast shadows (slower)")
    p.add_argument("--reflections", action=argparse.BooleanOptionalAction, default=False, help="floor reflections")
    p.add_argument("--multisamples", type=int, default=0, help="anti-aliasing samples of the off-screen buffer (default 0: fastest with software rendering)")
    p.add_argument("--gl", choices=("egl", "osmesa"), default=None, help="insist on an OpenGL backend")
    p.add_argument("--no-hud", dest="hud", action="store_false", help="leave out the HUD")
    add_data(p)
    p.add_argument("--split", default="test", help="demonstrations the human replays (default test)")
    add_out(p, "output .mp4 file", required=True)
    add_json(p, "also write the render summary printed on stdout as JSON to PATH")
    add_no_progress(p)
    p.set_defaults(func=_handle)


def _handle(args: argparse.Namespace) -> int:
    from pathlib import Path

    from pace_twin.files import check_output_folder

    size = parse_size(args.size)
    check_output_folder(Path(args.out).parent)
    from pace_twin.view.gl import GLUnavailableError, configure

    try:
        configure(args.gl)
        from pace_twin.render.episode import render_episode
        from pace_twin.view.renderer import RenderSettings

        result = render_episode(
            args.policy,
            args.seed,
            args.out,
            camera=args.camera,
            fps=args.fps,
            size=size,
            compare=args.compare,
            seconds=args.seconds,
            settings=RenderSettings(shadows=args.shadows, reflections=args.reflections, multisamples=args.multisamples),
            hud=args.hud,
            backend=args.gl,
            progress=not args.no_progress,
            split=args.split,
            **dataset_kwargs(args),
            **({"estimator": args.estimator} if args.estimator else {}),
        )
    except GLUnavailableError as exc:  # a setup problem, not a bug: one line, like bad input
        print(f"pace-twin render: error: {exc}", file=sys.stderr)
        return 2
    print(json.dumps(result.to_dict(), indent=2))
    if args.json not in (None, "-"):
        write_json(args.json, result.to_dict())
    return 0
