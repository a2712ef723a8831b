"""pace_twin.live: the MVN protocol, the receiver on 127.0.0.1, the replay sender, resampling, the
estimate pipeline and the assist loop's message schema."""

from __future__ import annotations

import json
import socket
import struct
import threading
import time

import numpy as np
import pytest

from pace_twin.live import protocol
from pace_twin.live.frames import WorkcellTransform, from_project, to_project
from pace_twin.live.pipeline import EstimatePipeline
from pace_twin.live.receiver import SampleQueue, StreamAssembler, StreamSample, UdpReceiver
from pace_twin.live.resampling import TimeCodeResampler
from pace_twin.live.sender import Impairments, SendReport, load_recording, send, stream_datagrams

FAST = 400.0  # replay speed: a 40 s demonstration in 0.1 s


def _receive_all(receiver: UdpReceiver, quiet_s: float = 0.3) -> list[StreamSample]:
    out, last = [], time.monotonic()
    while time.monotonic() - max(last, receiver.last_datagram) < quiet_s:
        s = receiver.get(timeout=0.02)
        if s is not None:
            out.append(s)
            last = time.monotonic()
    receiver.stop()
    while (s := receiver.get(timeout=0)) is not None:
        out.append(s)
    return out


def _send_async(recording, port, **kwargs) -> tuple[threading.Thread, dict]:
    result = {}

    def run():
        result["report"] = send(recording, port=port, speed=FAST, **kwargs)

    thread = threading.Thread(target=run)
    thread.start()
    return thread, result


# --- protocol ----------------------------------------------------------------------------------------


def test_header_is_24_bytes_big_endian_with_the_spec_fields():
    (dg,) = protocol.encode_sample(2, 0x01020304, 0x0A0B0C0D, [11], [[1.0, 2.0, 3.0]], character_id=2, props=1)
    assert dg[:6] == b"MXTP02" and len(dg) == 24 + 32
    assert dg[6:10] == bytes([1, 2, 3, 4]) and dg[10] == 0x80 and dg[11] == 1
    assert dg[12:16] == bytes([10, 11, 12, 13]) and dg[16] == 2 and dg[17] == 23 and dg[18] == 1
    assert struct.unpack(">H", dg[22:24])[0] == 32
    assert struct.unpack(">i3f4f", dg[24:]) == (11, 1.0, 2.0, 3.0, 1.0, 0.0, 0.0, 0.0)


@pytest.mark.parametrize("message_type,width", [(1, 3), (2, 4), (3, None)])
def test_pose_messages_round_trip(message_type, width):
    rng = np.random.default_rng(0)
    ids = np.arange(1, 24)
    pos = rng.normal(size=(23, 3)).astype(np.float32)
    orient = None if width is None else rng.normal(size=(23, width)).astype(np.float32)
    (dg,) = protocol.encode_sample(message_type, 7, 1234, ids, pos, orient)
    out = protocol.decode_datagram(dg)
    assert out.header.message_type == message_type and out.header.sample_counter == 7 and out.header.last
    assert out.header.time_code_ms == 1234 and out.header.items == 23
    np.testing.assert_array_equal(out.ids, ids)
    np.testing.assert_array_equal(out.positions, pos)
    if width is not None:
        np.testing.assert_array_equal(out.orientations, orient)


def test_a_large_sample_is_split_and_reassembled_in_any_datagram_order():
    ids = np.arange(1, 64)  # 23 body segments + 40 finger segments: 24 + 63 * 32 bytes > one MTU
    pos = np.arange(63 * 3, dtype=np.float32).reshape(63, 3)
    dgs = protocol.encode_sample(2, 5, 100, ids, pos, finger_segments=40)
    assert len(dgs) == 2 and dgs[0][10] == 0 and dgs[1][10] == 0x81 and all(len(d) <= 1472 for d in dgs)
    for order in (dgs, dgs[::-1]):
        asm = StreamAssembler("left", reorder_window=0)  # LeftHand: segment 15
        got = [s for d in order for s in asm.feed(d)]
        assert len(got) == 1 and got[0].sample_counter == 5 and got[0].t == 0.1
        np.testing.assert_array_equal(got[0].position, pos[14].astype(np.float64))


def test_segment_names():
    assert protocol.segment_id("RightHand") == 11 and protocol.segment_id("right") == 11
    assert protocol.segment_id("lefthand") == 15
    with pytest.raises(ValueError, match="--segment"):
        protocol.segment_id("tail")


# --- frames ------------------------------------------------------------------------------------------


def test_axes_and_units_per_message_type():
    p = np.array([[1.0, 2.0, 3.0]])  # project frame, m, z up
    np.testing.assert_allclose(from_project(p, 2), p)  # type 02: Z-up, metres
    np.testing.assert_allclose(from_project(p, 1), [[200.0, 300.0, 100.0]])  # Y-up (y' = z), cm
    for t in (1, 2, 3):
        for units in (None, "m", "cm"):
            np.testing.assert_allclose(to_project(from_project(p, t, units), t, units), p)
    with pytest.raises(ValueError, match="--position-units"):
        to_project(p, 2, "mm")


def test_workcell_transform():
    tf = WorkcellTransform.parse("1,2,0,90")
    np.testing.assert_allclose(tf.apply(np.array([[1.0, 0.0, 0.5]])), [[1.0, 3.0, 0.5]], atol=1e-12)
    x = np.random.default_rng(1).normal(size=(5, 3))
    np.testing.assert_allclose(tf.invert(tf.apply(x)), x, atol=1e-12)
    assert WorkcellTransform.parse(None).is_identity
    with pytest.raises(ValueError, match="--to-workcell"):
        WorkcellTransform.parse("1,2,3")


# --- ordering, gaps, malformed input -------------------------------------------------------------------


def _dg(counter, t_ms=None, segment=11):
    return protocol.encode_sample(2, counter, counter * 100 if t_ms is None else t_ms, [segment],
                                  [[counter, 0.0, 0.0]])[0]


def test_reordered_duplicate_and_late_samples():
    asm = StreamAssembler(reorder_window=2)
    released = []
    for c in (1, 0, 2, 1, 3, 5, 6, 7, 4, 0):
        released += [s.sample_counter for s in asm.feed(_dg(c))]
    # the start waits for the window: 0 overtaken by 1 is kept; 5 and 6 wait for 4 until 7 makes the
    # window (2) run out: 4 is then a gap, and late when it comes
    assert released == [0, 1, 2, 3, 5, 6, 7]
    c = asm.counters
    assert (c.duplicates, c.late, c.gaps, c.missing_samples) == (2, 1, 1, 1)
    assert list(asm.gaps) == [(4, 4)]


def test_ten_thousand_malformed_datagrams_are_counted_and_skipped():
    rng = np.random.default_rng(0)
    good = _dg(1)
    bad = []
    for i in range(10_000):
        kind = i % 5
        if kind == 0:  # random bytes (no magic)
            bad.append(rng.bytes(int(rng.integers(0, 200))))
        elif kind == 1:  # truncated header
            bad.append(good[: int(rng.integers(4, 24))])
        elif kind == 2:  # payload size field disagrees with the bytes
            bad.append(good[:22] + struct.pack(">H", 31) + good[24:])
        elif kind == 3:  # item count disagrees with the payload
            bad.append(good[:11] + bytes([2]) + good[12:])
        else:  # foreign magic
            bad.append(b"XXXX" + rng.bytes(60))
    asm = StreamAssembler(reorder_window=0)
    for data in bad:
        assert asm.feed(data) == []
    c = asm.counters
    assert c.datagrams == 10_000 and c.foreign + c.malformed == 10_000 and c.samples == 0
    assert c.foreign == 4000  # kinds 0 and 4
    assert [s.sample_counter for s in asm.feed(good)] == [1]  # still works


def test_malformed_traffic_on_the_port_neither_crashes_nor_stalls_the_receiver():
    recording = load_recording("demo:screw_placing", 60)
    with UdpReceiver(StreamAssembler(), port=0) as rx:
        junk = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        rng = np.random.default_rng(1)
        for i in range(10_000):  # paced so that the kernel's socket buffer never overflows
            junk.sendto(rng.bytes(int(rng.integers(1, 100))) if i % 2 else b"MXTP02" + rng.bytes(40),
                        ("127.0.0.1", rx.port))
            if i % 250 == 249:
                time.sleep(0.01)
        junk.close()
        thread, result = _send_async(recording, rx.port)
        got = _receive_all(rx)
        thread.join()
    assert [s.sample_counter for s in got] == list(range(len(recording.positions)))
    c = rx.counters
    assert c.foreign + c.malformed == 10_000 and c.malformed >= 5000 and c.datagrams == 10_000 + len(got)


def test_a_slow_consumer_drops_the_oldest_and_memory_stays_bounded():
    recording = load_recording("demo:screwing", 60)
    rx = UdpReceiver(StreamAssembler(), port=0, queue_size=32).start()
    thread, _ = _send_async(recording, rx.port)
    thread.join()
    time.sleep(0.2)
    assert len(rx.queue) <= 32
    got = _receive_all(rx)
    c = rx.counters
    assert len(got) <= 32 and c.queue_dropped == c.samples - len(got) and c.queue_dropped > 0
    assert got[-1].sample_counter == len(recording.positions) - 1  # the newest are kept


def test_sample_queue_bound():
    q = SampleQueue(3)
    for i in range(10):
        q.put(i)
    assert len(q) == 3 and q.counters.queue_dropped == 7 and [q.get(0), q.get(0), q.get(0), q.get(0)] == [7, 8, 9, None]


# --- sender -> receiver on the loopback interface -------------------------------------------------------


@pytest.mark.parametrize("message_type", [1, 2, 3])
def test_round_trip_reproduces_the_recording(message_type):
    recording = load_recording("demo:rail_placing", 60)
    with UdpReceiver(StreamAssembler(message_type=message_type), port=0) as rx:
        thread, result = _send_async(recording, rx.port, message_type=message_type)
        got = _receive_all(rx)
        thread.join()
    assert [s.sample_counter for s in got] == list(range(len(recording.positions)))
    assert [s.time_code_ms for s in got] == [round(1000 * i / 60) for i in range(len(got))]
    pos = np.array([s.position for s in got])
    if message_type == 2:  # metres, z up: exactly the float32 values
        np.testing.assert_array_equal(pos, recording.positions.astype(np.float32).astype(np.float64))
    else:  # centimetres, y up: float32 precision of the converted values
        np.testing.assert_allclose(pos, recording.positions, rtol=2e-7, atol=1e-7)
    assert rx.counters.gaps == 0 and rx.counters.duplicates == 0


def test_units_override_and_workcell_transform_on_both_ends():
    recording = load_recording("demo:screwing", 60)
    tf = WorkcellTransform(0.5, -0.2, 0.1, 30.0)
    asm = StreamAssembler(units="cm", transform=tf)
    got = [s for _, d in stream_datagrams(recording, units="cm", transform=tf) for s in asm.feed(d)]
    np.testing.assert_allclose([s.position for s in got], recording.positions, atol=1e-6)
    wrong = StreamAssembler(units="m")  # a receiver that takes the centimetres for metres
    got = [s for _, d in stream_datagrams(recording, units="cm") for s in wrong.feed(d)]
    np.testing.assert_allclose(got[0].position, recording.positions[0] * 100, rtol=1e-6)


def test_impairments_are_seeded():
    recording = load_recording("demo:screwing", 60)
    imp = Impairments(loss=0.1, duplicate=0.1, reorder=0.1, seed=3)
    a, b = SendReport(), SendReport()
    da = [d for _, d in stream_datagrams(recording, impairments=imp, report=a)]
    db = [d for _, d in stream_datagrams(recording, impairments=imp, report=b)]
    assert da == db and a.dropped == b.dropped and a.duplicated > 0 and a.reordered > 0
    with pytest.raises(ValueError, match="--loss"):
        Impairments(loss=1.5)


def test_lossy_reordered_duplicated_stream_gives_the_file_paths_phases_on_the_surviving_samples():
    recording = load_recording("demo:screwing", 60)
    imp = Impairments(loss=0.10, duplicate=0.10, reorder=0.10, seed=0)
    with UdpReceiver(StreamAssembler(reorder_window=3), port=0) as rx:
        thread, result = _send_async(recording, rx.port, impairments=imp)
        got = _receive_all(rx)
        thread.join()
    report = result["report"]
    sent = [i for i in range(len(recording.positions)) if i not in set(report.dropped)]
    counters = [s.sample_counter for s in got]
    assert counters == sorted(set(counters))  # in order, no duplicates
    # a datagram reordered behind more than the window's samples arrives too late: counted, not used
    assert set(counters) <= set(sent) and len(sent) - len(counters) == rx.counters.late < 10
    assert rx.counters.duplicates >= report.duplicated
    assert rx.counters.missing_samples == len(recording.positions) - len(counters)
    lost = set(range(len(recording.positions))) - set(counters)

    # the file path: the recording's surviving samples, decoded the same way, through the same pipeline
    asm = StreamAssembler()
    file_samples = [s for _, d in stream_datagrams(recording) for s in asm.feed(d) if s.sample_counter not in lost]
    live = EstimatePipeline("os-dtw-wp", ["screwing"])
    ref = EstimatePipeline("os-dtw-wp", ["screwing"])
    a = [r for s in got for r in live.push(s)]
    b = [r for s in file_samples for r in ref.push(s)]
    assert len(a) == len(b) > 300
    assert [r.t for r in a] == [r.t for r in b]
    np.testing.assert_array_equal([r.phase for r in a], [r.phase for r in b])
    assert any(r.filled for r in a)


# --- resampling ------------------------------------------------------------------------------------------


def _samples(times, values):
    return [StreamSample(i, int(round(t * 1000)), t, v, 0) for i, (t, v) in enumerate(zip(times, values))]


def test_a_stream_at_the_estimators_rate_passes_through_unchanged():
    values = np.random.default_rng(0).normal(size=(50, 3))
    rs = TimeCodeResampler(0.1)
    out = [g for s in _samples(np.arange(50) * 0.1, values) for g in rs.push(s)]
    assert len(out) == 50 and not any(g.filled for g in out)
    np.testing.assert_array_equal([g.position for g in out], values)  # the samples themselves, no arithmetic


def test_resampling_follows_the_file_rule():
    from pace_twin.data.io import resample

    times = np.round(np.arange(600) / 60, 3)  # 60 Hz on a millisecond time code
    values = np.cumsum(np.random.default_rng(0).normal(size=(600, 3)), axis=0)
    rs = TimeCodeResampler(0.1)
    out = np.array([g.position for s in _samples(times, values) for g in rs.push(s)])
    np.testing.assert_allclose(out, resample(times, values, 0.1), atol=1e-12)


def test_a_gap_is_interpolated_across_and_flagged():
    rs = TimeCodeResampler(0.1)
    s = _samples([0.0, 0.1, 0.5], [np.zeros(3), np.ones(3), 5 * np.ones(3)])
    s[2] = s[2]._replace(sample_counter=5)
    out = [g for x in s for g in rs.push(x)]
    assert [round(g.t, 6) for g in out] == [0.0, 0.1, 0.2, 0.3, 0.4, 0.5]
    assert [g.filled for g in out] == [False, False, True, True, True, False]
    np.testing.assert_allclose(out[3].position, 3 * np.ones(3))


# --- commands --------------------------------------------------------------------------------------------


def test_live_estimate_replay_writes_the_contract_keys(tmp_path):
    from pace_twin.cli import main

    out = tmp_path / "phases.jsonl"
    assert main(["live", "estimate", "--action", "screwing", "--estimator", "os-dtw-eu", "--replay",
                 "demo:screwing", "--samples", "25", "--out", str(out), "--json", str(tmp_path / "s.json")]) == 0
    lines = [json.loads(x) for x in out.read_text().splitlines()]
    assert len(lines) == 25
    for key in ("t", "sample_counter", "phase", "confidence", "completion_s"):
        assert all(key in r for r in lines)
    assert lines[1]["t"] == pytest.approx(0.1) and lines[1]["sample_counter"] == 6
    assert 0 <= lines[-1]["phase"] <= 1 and lines[-1]["completion_s"] > 0
    assert json.loads((tmp_path / "s.json").read_text())["counters"]["samples"] > 0


@pytest.mark.parametrize("argv,field", [
    (["live", "estimate", "--replay", "demo"], "--action"),
    (["live", "estimate", "--actions", "all", "--replay", "demo"], "--actions"),
    (["live", "send", "demo", "--loss", "1.2"], "--loss"),
    (["live", "send", "demo", "--speed", "0"], "--speed"),
    (["live", "assist", "--policy", "oracle", "--replay", "demo"], "--policy"),
])
def test_bad_options_are_one_line_errors(argv, field, capsys):
    from pace_twin.cli import main

    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and field in err[0]


def test_live_assist_messages_follow_the_versioned_schema(tmp_path):
    jsonschema = pytest.importorskip("jsonschema")
    from pace_twin.cli import main
    from pace_twin.live.messages import SCHEMA, SCHEMA_VERSION, validate

    jsonschema.Draft202012Validator.check_schema(SCHEMA)
    out = tmp_path / "assist.jsonl"
    assert main(["live", "assist", "--policy", "pace", "--replay", "demo", "--out", str(out)]) == 0
    lines = [json.loads(x) for x in out.read_text().splitlines()]
    for line in lines:
        validate(line)
        assert line["schema_version"] == SCHEMA_VERSION
    kinds = [m["type"] for m in lines]
    assert kinds[-1] == "summary" and lines[-1]["complete"] and "decision" in kinds
    decisions = [m for m in lines if m["type"] == "decision"]
    assert sum(m["decision"] == "assist" for m in decisions) == 3
    events = [m["event"] for m in lines if m["type"] == "event"]
    assert events.count("joint_started") == 3 and events.count("joint_ended") == 3
    bad = dict(decisions[0])
    del bad["decision"]
    with pytest.raises(jsonschema.ValidationError):
        validate(bad)
    with pytest.raises(jsonschema.ValidationError):
        validate({**decisions[0], "schema_version": SCHEMA_VERSION + 1})


@pytest.mark.slow
def test_live_estimate_on_the_network_matches_replay(tmp_path):
    """The commands end to end: ``live estimate`` listening in its own process, ``live send`` replaying to
    it, vs ``--replay``. The sender and the replay run in this process: a sender that first had to start
    an interpreter could miss the listener's 2 s of patience on a loaded machine."""
    import os
    import subprocess
    import sys

    from pace_twin.cli import main

    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        port = str(s.getsockname()[1])
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(p for p in sys.path if p)}
    estimate = ["live", "estimate", "--action", "screw_placing"]
    rx = subprocess.Popen([sys.executable, "-m", "pace_twin", *estimate, "--port", port, "--timeout", "2",
                           "--out", str(tmp_path / "net.jsonl")], stderr=subprocess.PIPE, text=True, env=env)
    assert "listening on 127.0.0.1:" + port in rx.stderr.readline()
    assert main(["live", "send", "demo:screw_placing", "--port", port, "--speed", "50"]) == 0
    # the replay while the listener waits out its 2 s without data
    assert main([*estimate, "--replay", "demo:screw_placing", "--out", str(tmp_path / "file.jsonl")]) == 0
    assert rx.wait(timeout=60) == 0
    net = (tmp_path / "net.jsonl").read_text()
    assert net == (tmp_path / "file.jsonl").read_text() and len(net.splitlines()) > 100


# --- the live twin -----------------------------------------------------------------------------------------


def _replay(source):
    from pace_twin.live.sources import replay_samples

    return replay_samples(source, StreamAssembler())


def test_the_twins_hand_follows_the_stream():
    from pace_twin.live.twin import LiveTwinRunner
    from pace_twin.twin.scene import TIMESTEP

    recording = load_recording("demo", 60)
    sent = recording.positions.astype(np.float32).astype(np.float64)  # what the stream carries
    codes = np.round(np.arange(len(sent)) * 1000 / 60) / 1000  # on its millisecond time code
    runner = LiveTwinRunner("pace", _replay("demo"), seed=0)
    hand = runner.twin.scene.hand_mocap
    for _ in range(30):  # 3 s of stream in 0.1 s steps: the hand is where the stream is
        runner.advance(0.1)
        t = runner.time - TIMESTEP  # the hand was set for the last physics step taken
        expected = [np.interp(t, codes, sent[:, k]) for k in range(3)]
        np.testing.assert_allclose(runner.data.mocap_pos[hand], expected, atol=1e-9)
    assert runner.time == pytest.approx(3.0, abs=0.003)
    assert runner.status()["phase_true"] is None and 0 < runner.status()["phase_estimate"] < 0.5


@pytest.mark.slow
def test_live_twin_runs_the_task_on_the_stream_and_renders(tmp_path):
    from pace_twin.cli import main

    out = tmp_path / "live.mp4"
    assert main(["live", "twin", "--replay", "demo", "--json", str(tmp_path / "twin.json")]) == 0
    twin = json.loads((tmp_path / "twin.json").read_text())["twin"]
    assert twin["done"] and twin["joint_actions_done"] == 3 and twin["decisions"] >= 3
    # the human's actions end by the end-of-action rule, in task order, the stream driving them
    human = [a["action"] for a in twin["actions"] if a["actor"] == "human"]
    assert human == ["rail_placing", "screw_placing", "screwing"]
    assert main(["live", "twin", "--replay", "demo", "--out", str(out), "--seconds", "2", "--fps", "10",
                 "--size", "160x120", "--no-progress"]) == 0
    manifest = json.loads(out.with_suffix(".json").read_text())
    assert out.stat().st_size > 0 and manifest["frames"] == 20 and manifest["fps"] == 10


def test_the_published_schema_file_is_the_code_s():
    from pathlib import Path

    from pace_twin.live.messages import SCHEMA, SCHEMA_VERSION

    path = Path(__file__).resolve().parent.parent / "docs" / f"live-assist.schema.v{SCHEMA_VERSION}.json"
    assert json.loads(path.read_text()) == SCHEMA


def test_actions_auto_follows_the_task_with_the_end_of_action_rule(tmp_path):
    from pace_twin.cli import main

    out = tmp_path / "auto.jsonl"
    assert main(["live", "estimate", "--actions", "auto", "--replay", "demo", "--out", str(out)]) == 0
    lines = [json.loads(x) for x in out.read_text().splitlines()]
    order = [a for i, a in enumerate(r["action"] for r in lines) if i == 0 or lines[i - 1]["action"] != a]
    assert order == ["rail_placing", "co_transport", "screw_placing", "key_handover_1", "screwing", "key_handover_2"]
    for i, r in enumerate(lines[1:], start=1):
        if r["action"] != lines[i - 1]["action"] and lines[i - 1]["action"] in ("rail_placing", "screw_placing", "screwing"):
            assert lines[i - 1]["phase"] >= 0.95 > lines[i - 2]["phase"]  # the rule ends the action there
    joint = [r for r in lines if r["action"] == "co_transport"]
    assert all(r["phase"] == 1.0 and r["completion_s"] is None and r["confidence"] is None for r in joint)


def test_publisher_to_a_udp_address():
    from pace_twin.live.publish import Publisher

    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as listener:
        listener.bind(("127.0.0.1", 0))
        listener.settimeout(2)
        with Publisher(f"udp://127.0.0.1:{listener.getsockname()[1]}") as pub:
            pub.publish({"schema_version": 1, "t": 0.5})
        assert json.loads(listener.recv(65536)) == {"schema_version": 1, "t": 0.5}
    with pytest.raises(ValueError, match="--out"):
        Publisher("udp://nowhere")
