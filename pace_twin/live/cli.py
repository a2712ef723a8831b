"""``pace-twin live estimate | assist | twin | send``: the estimators and PACE on a real-time Xsens MVN stream.

    pace-twin live send demo --port 9763 --speed 1 --loss 0.05          # replay the built-in task
    pace-twin live estimate --action screwing --estimator os-dtw-wp --port 9763 --out phases.jsonl
    pace-twin live assist --policy pace --port 9763 --out udp://127.0.0.1:9800
    pace-twin live twin --policy pace --port 9763 --out live.mp4 --fps 10

Message layouts: docs/live.md.
"""

from __future__ import annotations

import argparse
import json
import sys

from pace_twin.cli_options import add_data, add_json, add_no_progress, add_out, add_seed, dataset_kwargs, write_json

__all__ = ["add_commands"]


def _add_stream_options(p: argparse.ArgumentParser) -> None:
    """Where the samples come from and how to read them (shared by estimate and assist)."""
    from pace_twin.live.protocol import DEFAULT_PORT

    p.add_argument("--port", type=int, default=DEFAULT_PORT, help=f"UDP port to listen on (default {DEFAULT_PORT}, the MVN default)")
    p.add_argument("--host", default="127.0.0.1", help="address to listen on (default 127.0.0.1; 0.0.0.0 for every interface)")
    p.add_argument("--replay", default=None, metavar="FILE",
                   help="feed the pipeline from FILE (.csv, .npz, .mvnx, or demo[:ACTION]) instead of the network")
    p.add_argument("--rate", type=float, default=60.0, metavar="HZ", help="stream rate of --replay, Hz (default 60)")
    p.add_argument("--timeout", type=float, default=10.0, metavar="S", help="stop after S seconds without data (default 10)")
    p.add_argument("--position-units", choices=("m", "cm"), default=None,
                   help="units of the stream's positions (default: the message type's, see docs/live.md)")
    p.add_argument("--to-workcell", default=None, metavar="X,Y,Z,YAW",
                   help="suit frame to workcell frame: translation (m) and yaw about z (deg); default identity")
    p.add_argument("--segment", default="RightHand", help="segment followed (default RightHand; 'left' for LeftHand)")
    p.add_argument("--message-type", type=int, choices=(1, 2, 3), default=None,
                   help="pose message type to follow (default: the first one received)")
    p.add_argument("--character", type=int, default=0, help="character (avatar) ID to follow (default 0)")
    p.add_argument("--reorder-window", type=int, default=3, metavar="N",
                   help="samples a sample waits for a missing earlier one (default 3)")
    p.add_argument("--queue", type=int, default=1024, metavar="N",
                   help="samples buffered for a slow consumer; the oldest is dropped beyond (default 1024)")
    add_data(p)
    p.add_argument("--end-phase", type=float, default=None, metavar="TAU",
                   help="end-of-action rule: the human's part is done when the phase reaches TAU (default 0.95)")
    add_json(p, "also write the run's summary (counters, gaps) as JSON to PATH ('-': stdout)")


def _add_jsonl_out(p: argparse.ArgumentParser) -> None:
    add_out(p, "JSON lines to PATH (.jsonl), udp://HOST:PORT or - (default: stdout)")


def _add_policy_options(p: argparse.ArgumentParser, seed_help: str) -> None:
    p.add_argument("--policy", default="pace", help="explicit, no-phase, pace-eu or pace (default pace)")
    p.add_argument("--estimator", default=None, help="override the estimator the policy was trained with")
    add_seed(p, seed_help)
    p.add_argument("--lam", type=float, default=3.0, help="weight of human idle time in the cost (default 3)")


def add_commands(subparsers) -> None:
    p = subparsers.add_parser("live", help="the estimators and PACE on a real-time Xsens MVN network stream",
                              description="Receive an Xsens MVN real-time network stream (UDP) and run the "
                                          "progress estimators or the PACE loop on it; replay recordings as "
                                          "such a stream.")
    sub = p.add_subparsers(dest="live_command", metavar="LIVE_COMMAND")

    e = sub.add_parser("estimate", help="phase, confidence and completion time per estimator sample, as JSON lines",
                       description="Listen to the stream and write one JSON object per estimator sample: t, "
                                   "sample_counter, action, phase, confidence, completion_s, remaining_s, "
                                   "elapsed_s, filled.")
    e.add_argument("--action", default=None, help="human-only action followed: rail_placing, screw_placing or screwing")
    e.add_argument("--actions", default=None, metavar="auto",
                   help="'auto': follow the task's action sequence with the end-of-action rule (instead of --action)")
    e.add_argument("--estimator", default="os-dtw-wp", help="estimator name or module:attr (default os-dtw-wp)")
    e.add_argument("--samples", type=int, default=None, metavar="N", help="stop after N estimator samples")
    _add_stream_options(e)
    _add_jsonl_out(e)
    e.set_defaults(func=_estimate)

    a = sub.add_parser("assist", help="the PACE loop on the stream: decisions as versioned JSON lines",
                       description="Run a policy on the stream: the human's action, elapsed time and phase from "
                                   "the stream, the robot's state from a robot driven by the duration model; "
                                   "publish decisions, events and a summary (schema in docs/live.md).")
    _add_policy_options(a, "random seed of the robot's durations (default 0)")
    _add_stream_options(a)
    _add_jsonl_out(a)
    a.set_defaults(func=_assist)

    t = sub.add_parser("twin", help="the MuJoCo twin mirroring the stream, to a video and/or MuJoCo's viewer",
                       description="Run the physics twin on the stream: the mocap hand follows it, the robot "
                                   "runs its skills on the policy's live decisions; render off-screen to an "
                                   "MP4 with the HUD (--out) or show MuJoCo's viewer (--viewer, needs a display).")
    _add_policy_options(t, "random seed of the tray and the robot's first move (default 0)")
    add_out(t, "render off-screen to this MP4 (contact sheet and manifest beside it)", metavar="VIDEO.mp4")
    t.add_argument("--fps", type=float, default=10.0, help="video frames per second of stream time (default 10)")
    t.add_argument("--size", default="640x480", help="WIDTHxHEIGHT of the video (default 640x480)")
    t.add_argument("--camera", default="overview", help="camera: overview, shoulder or assembly (default overview)")
    t.add_argument("--viewer", action="store_true", help="show MuJoCo's interactive viewer (needs a display)")
    t.add_argument("--seconds", type=float, default=None, metavar="S", help="stop after S seconds of stream (default: its end)")
    add_no_progress(t)
    _add_stream_options(t)
    t.set_defaults(func=_twin)

    s = sub.add_parser("send", help="replay a recording as an MVN stream (loss, reordering, duplicates, jitter)",
                       description="Send a recording (.mvnx, .csv, .npz, 'demo' for the whole task or "
                                   "demo:ACTION[:INDEX]) as an MVN pose stream over UDP.")
    s.add_argument("file", metavar="FILE", help="recording: .mvnx, .csv, .npz, demo or demo:ACTION[:INDEX]")
    s.add_argument("--port", type=int, default=9763, help="destination UDP port (default 9763)")
    s.add_argument("--host", default="127.0.0.1", help="destination address (default 127.0.0.1)")
    s.add_argument("--speed", type=float, default=1.0, metavar="X", help="replay speed, x real time (default 1)")
    s.add_argument("--rate", type=float, default=60.0, metavar="HZ", help="stream rate, Hz (default 60)")
    s.add_argument("--loss", type=float, default=0.0, metavar="P", help="probability a datagram is dropped (default 0)")
    s.add_argument("--duplicate", type=float, default=0.0, metavar="P", help="probability a datagram is sent twice (default 0)")
    s.add_argument("--reorder", type=float, default=0.0, metavar="P",
                   help="probability a datagram is held back behind the next one (default 0)")
    s.add_argument("--jitter", type=float, default=0.0, metavar="S", help="uniform extra delay per datagram, up to S seconds (default 0)")
    add_seed(s, "random seed of the impairments (default 0)")
    s.add_argument("--position-units", choices=("m", "cm"), default=None,
                   help="units of the positions sent (default: the message type's, see docs/live.md)")
    s.add_argument("--message-type", type=int, choices=(1, 2, 3), default=2,
                   help="pose message: 1 Euler, 2 quaternion, 3 point positions (default 2)")
    s.add_argument("--segment", default="RightHand", help="segment the positions are sent as (default RightHand)")
    s.add_argument("--to-workcell", default=None, metavar="X,Y,Z,YAW",
                   help="the receiver's workcell transform, inverted before sending (default identity)")
    s.add_argument("--action", default="rail_placing", help="labels a file's trajectory when read (default rail_placing)")
    add_data(s, "dataset folder for demo (default: the built-in dataset)")
    add_json(s, "write what was sent (counts) as JSON to PATH ('-': stdout)")
    s.set_defaults(func=_send)
    p.set_defaults(func=lambda args: (p.print_help(), 2)[1])


def _dataset(args):
    return dataset_kwargs(args).get("dataset")


def _assembler(args):
    from pace_twin.live.frames import WorkcellTransform
    from pace_twin.live.receiver import StreamAssembler

    return StreamAssembler(args.segment, message_type=args.message_type, units=args.position_units,
                           transform=WorkcellTransform.parse(args.to_workcell), character_id=args.character,
                           reorder_window=args.reorder_window)


def _samples(args, assembler, dataset):
    """The stream's samples (network or --replay) and a function giving the receiver's state."""
    from pace_twin.live.sources import network_samples, replay_samples

    if args.replay is not None:
        return replay_samples(args.replay, assembler, rate=args.rate, message_type=args.message_type or 2,
                              units=args.position_units, dataset=dataset), None
    from pace_twin.live.receiver import UdpReceiver

    receiver = UdpReceiver(assembler, host=args.host, port=args.port, queue_size=args.queue).start()
    print(f"pace-twin live: listening on {receiver.host}:{receiver.port} (udp)", file=sys.stderr)
    return network_samples(receiver, args.timeout), receiver


def _summary(args, assembler, extra: dict) -> dict:
    from pace_twin import __version__
    from pace_twin.live.protocol import SPEC

    options = {k: v for k, v in vars(args).items() if k not in ("func", "command", "live_command")}
    doc = {"command": f"live {args.live_command}", "options": options, "pace_twin_version": __version__,
           "protocol": SPEC, "counters": assembler.counters.to_dict(),
           "gaps": [[g.first, g.last] for g in assembler.gaps], **extra}
    c = doc["counters"]
    print(f"pace-twin live: {c['samples']} samples from {c['datagrams']} datagrams; skipped {c['foreign']} foreign, "
          f"{c['malformed']} malformed, {c['duplicates']} duplicate, {c['late']} late; {c['gaps']} gaps "
          f"({c['missing_samples']} samples missing), {c['queue_dropped']} dropped by the queue", file=sys.stderr)
    write_json(args.json, doc)
    return doc


def _end_phase(args) -> float:
    from pace_twin.live.pipeline import DEFAULT_END_PHASE

    return DEFAULT_END_PHASE if args.end_phase is None else args.end_phase


def _follow(args, assembler, dataset, handle) -> None:
    """Feed the stream's samples to ``handle(sample)`` until it returns True or the stream ends."""
    samples, _ = _samples(args, assembler, dataset)
    try:
        for sample in samples:
            if handle(sample):
                break
    finally:
        samples.close()


def _estimate(args) -> int:
    from pace_twin.live.pipeline import EstimatePipeline, parse_actions
    from pace_twin.live.publish import Publisher

    actions = parse_actions(args.actions, args.action)
    if args.samples is not None and args.samples < 1:
        raise ValueError(f"--samples: expected N >= 1, got {args.samples}")
    dataset = _dataset(args)
    pipeline = EstimatePipeline(args.estimator, actions, dataset, end_phase=_end_phase(args))
    assembler = _assembler(args)
    limit = args.samples if args.samples is not None else float("inf")
    with Publisher(args.out) as out:
        def handle(sample) -> bool:
            for record in pipeline.push(sample):
                out.publish(record.to_json())
                if out.lines >= limit:
                    return True
            return pipeline.done

        _follow(args, assembler, dataset, handle)
        _summary(args, assembler, {"records": out.lines, "estimator": args.estimator,
                                   "resampler_skipped": pipeline.resampler.skipped})
    return 0


def _assist(args) -> int:
    from pace_twin.live.assist import AssistLoop
    from pace_twin.live.publish import Publisher

    dataset = _dataset(args)
    loop = AssistLoop(args.policy, estimator=args.estimator, dataset=dataset, seed=args.seed, lam=args.lam,
                      end_phase=_end_phase(args))
    assembler = _assembler(args)
    with Publisher(args.out) as out:
        def handle(sample) -> bool:
            for message in loop.push(sample):
                out.publish(message)
            return loop.complete

        _follow(args, assembler, dataset, handle)
        summary = loop.summary(assembler.counters.to_dict())
        out.publish(summary)
        _summary(args, assembler, {"messages": out.lines, "policy": args.policy, "assist": summary})
    return 0


def _send(args) -> int:
    from pace_twin.live.frames import WorkcellTransform
    from pace_twin.live.sender import Impairments, check_speed, load_recording, send

    check_speed(args.speed)
    impairments = Impairments(args.loss, args.duplicate, args.reorder, args.jitter, args.seed)
    recording = load_recording(args.file, args.rate, action=args.action, dataset=_dataset(args))
    print(f"pace-twin live send: {len(recording.positions)} samples at {recording.rate:g} Hz "
          f"({len(recording.positions) / recording.rate / args.speed:.1f} s at x{args.speed:g}) -> "
          f"{args.host}:{args.port}", file=sys.stderr)
    report = send(recording, host=args.host, port=args.port, speed=args.speed, message_type=args.message_type,
                  segment=args.segment, units=args.position_units,
                  transform=WorkcellTransform.parse(args.to_workcell), impairments=impairments)
    doc = {"source": recording.source, "rate_hz": recording.rate, **report.to_dict()}
    print(json.dumps(doc), file=sys.stderr)
    write_json(args.json, doc)
    return 0


def _twin(args) -> int:
    import os

    from pace_twin.render.cli import parse_size

    size = parse_size(args.size)
    if args.seconds is not None and not args.seconds > 0:
        raise ValueError(f"--seconds: expected seconds > 0, got {args.seconds}")
    if args.viewer and args.out:
        raise ValueError("--viewer, --out: choose one (the viewer shows the twin, --out records it)")
    if args.viewer:
        if not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
            raise ValueError("--viewer: no display (DISPLAY is not set); record a video with --out instead")
        if "mujoco" not in sys.modules:
            os.environ["MUJOCO_GL"] = "glfw"
    elif args.out:
        from pace_twin.view.gl import configure

        configure()
    from pace_twin.live.twin import LiveTwinRunner

    dataset = _dataset(args)
    assembler = _assembler(args)
    samples, _ = _samples(args, assembler, dataset)
    try:
        runner = LiveTwinRunner(args.policy, samples, args.seed, estimator=args.estimator, dataset=dataset,
                                lam=args.lam, end_phase=_end_phase(args))
        if args.viewer:
            import mujoco.viewer

            with mujoco.viewer.launch_passive(runner.model, runner.data) as viewer:
                while not runner.done and viewer.is_running() and runner.time < (args.seconds or float("inf")):
                    runner.advance(1.0 / args.fps)
                    viewer.sync()
        elif args.out:
            from pace_twin.render.episode import render_runners

            render_runners([runner], args.out, camera=args.camera, fps=args.fps, size=size, seed=args.seed,
                           seconds=args.seconds,
                           progress=not args.no_progress, extra={"live": {"receiver": assembler.counters.to_dict()}})
        else:
            runner.run(args.seconds)
    finally:
        samples.close()
    summary = runner.summary()
    print(f"pace-twin live twin: {summary['stream_seconds']:.1f} s of stream in {summary['wall_since_first_sample_s']:.1f} s, "
          f"{summary['joint_actions_done']} joint actions, {summary['decisions']} decisions, "
          f"{summary['cubes_sorted']} cubes sorted, cost {summary['cost']:.1f}", file=sys.stderr)
    _summary(args, assembler, {"twin": summary})
    return 0
