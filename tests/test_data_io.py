"""pace_twin.data files: dataset directories, CSV/NPZ/MVNX readers and writers, bad input, the CLI."""

from __future__ import annotations

import json

import numpy as np
import pytest

from pace_twin.cli import main
from pace_twin.data import (
    generate_dataset,
    import_files,
    load_dataset,
    read_csv,
    read_mvnx,
    read_npz,
    read_trajectory,
    save_dataset,
    write_csv,
    write_mvnx,
    write_npz,
)
from pace_twin.data.mvnx import NAMESPACE


@pytest.fixture(scope="module")
def small():
    return generate_dataset(seed=3, actions=("rail_placing", "screwing"))


def files_under(path):
    return sorted(p for p in path.rglob("*") if p.is_file()) if path.exists() else []


def test_dataset_directory_round_trip(small, tmp_path):
    manifest = save_dataset(small, tmp_path / "ds")
    doc = json.loads(manifest.read_text())
    assert doc["format"] == "pace-twin-dataset" and doc["dt"] == 0.1
    assert doc["units"] == {"time": "s", "position": "m"}
    assert doc["meta"]["generator"]["seed"] == 3 and doc["meta"]["generator"]["version"]
    assert len(doc["actions"]["rail_placing"]["test"]) == 24
    back = load_dataset(tmp_path / "ds")
    assert back.actions == small.actions
    for (s1, a), (s2, b) in zip(small.trajectories(), back.trajectories(), strict=True):
        assert (s1, a.name) == (s2, b.name)
        assert np.array_equal(a.positions, b.positions) and np.array_equal(a.phase, b.phase)
        assert dict(a.meta) == dict(b.meta)
    assert back.meta == small.meta


def test_mvnx_round_trip_exact(small, tmp_path):
    ref = small.reference("screwing")
    for version in (3, 4):
        path = tmp_path / f"ref_v{version}.mvnx"
        write_mvnx(path, ref, version=version)
        back = read_mvnx(path, "screwing", ref.subject, ref.trial)
        assert back.meta["mvnx_version"] == str(version) and back.meta["frame_rate_hz"] == pytest.approx(10.0)
        np.testing.assert_allclose(back.positions, ref.positions, rtol=0, atol=1e-12)
        assert back.phase is None  # MVNX carries no phase


def _mvnx(frames_xml: str, segments=("Pelvis", "RightHand", "LeftHand"), version="4", rate="60") -> str:
    segs = "".join(f'<segment label="{s}" id="{i + 1}"><points><point label="p{i}"><pos_b>0 0 0</pos_b></point>'
                   f"</points></segment>" for i, s in enumerate(segments))
    return (f'<?xml version="1.0" encoding="UTF-8" standalone="no"?>\n'
            f'<mvnx version="{version}" xmlns="{NAMESPACE}">\n<mvn version="2022.0.0" build="1"/>\n'
            f'<comment>test</comment>\n'
            f'<subject label="s1" frameRate="{rate}" segmentCount="{len(segments)}" recDate="x">\n'
            f"<segments>{segs}</segments>\n"
            f'<sensors><sensor label="RightHand"/><sensor label="Pelvis"/></sensors>\n'
            f'<joints><joint label="jRightWrist"><connector1>RightForeArm/jRightWrist</connector1></joint></joints>\n'
            f'<frames segmentCount="{len(segments)}" sensorCount="2" jointCount="1">\n{frames_xml}</frames>\n'
            f"</subject>\n</mvnx>\n")


def _frame(time_ms, positions, kind="normal", index=None):
    pos = " ".join(f"{v:.6f}" for p in positions for v in p)
    idx = "" if index is None else f' index="{index}" tc="00:00:00:00" ms="{1700000000000 + time_ms}"'
    orient = " ".join(["1 0 0 0"] * len(positions))
    return (f'<frame time="{time_ms}"{idx} type="{kind}">\n<orientation>{orient}</orientation>\n'
            f"<position>{pos}</position>\n</frame>\n")


def hand_at(t):
    """A right-hand path linear in time (so linear resampling is exact)."""
    return np.array([0.1 + 0.2 * t, -0.9 - 0.05 * t, 1.0 + 0.01 * t])


def test_mvnx_real_layout_several_segments(tmp_path):
    frames = "".join(_frame(0, [[99, 99, 99]] * 3, kind=k) for k in ("identity", "tpose", "tpose-isb"))
    times_ms = [int(round(i * 1000 / 60)) for i in range(200)]  # 60 Hz, integer milliseconds as Xsens writes
    for i, ms in enumerate(times_ms):
        frames += _frame(ms, [[0, 0, 1], hand_at(ms / 1000), [5, 5, 5]], index=i)
    path = tmp_path / "take.mvnx"
    path.write_text(_mvnx(frames))
    traj = read_trajectory(path, "rail_placing", subject=7, trial=1)
    assert traj.meta["frame_rate_hz"] == 60.0 and traj.meta["frames"] == 200
    assert traj.dt == 0.1
    assert len(traj) == int(times_ms[-1] / 100) + 1  # grid from the first frame while inside the recording
    expected = np.array([hand_at(t) for t in traj.times])
    np.testing.assert_allclose(traj.positions, expected, atol=1e-6)  # 6-decimal text, exact interpolation
    # a version 3 file without a namespace reads too
    path3 = tmp_path / "take3.mvnx"
    path3.write_text(_mvnx(frames, version="3").replace(f' xmlns="{NAMESPACE}"', ""))
    np.testing.assert_allclose(read_mvnx(path3, "rail_placing").positions, traj.positions)


def _bad_mvnx_cases():
    good = "".join(_frame(i * 100, [[0, 0, 1], hand_at(i / 10), [5, 5, 5]], index=i) for i in range(30))
    nan_frames = good.replace(_frame(700, [[0, 0, 1], hand_at(0.7), [5, 5, 5]], index=7),
                              _frame(700, [[0, 0, 1], [np.nan, 0, 0], [5, 5, 5]], index=7))
    dup = good.replace('time="1200"', 'time="1100"')
    back = good.replace('time="1200"', 'time="900"')
    short = "".join(_frame(0, [[0, 0, 1], hand_at(0), [5, 5, 5]], index=0) for _ in range(1))
    return {
        "missing_segment": (_mvnx(good, segments=("Pelvis", "LeftHand", "Head")), "no segment labelled 'RightHand'"),
        "nan": (_mvnx(nan_frames), "frame 7: .*NaN/inf"),
        "duplicate": (_mvnx(dup), "frame 12: duplicate time"),
        "non_monotonic": (_mvnx(back), "frame 12: non-monotonic time"),
        "malformed": (_mvnx(good)[:-40], "malformed XML at line"),
        "wrong_count": (_mvnx(good.replace("<position>0.000000 0.000000 1.000000 ", "<position>", 1)),
                        "frame 0: field 'position' has 6 values, expected 3 per segment x 3"),
        "short": (_mvnx(short), "too short"),
        "version": (_mvnx(good, version="9"), "unsupported MVNX version '9'"),
    }


@pytest.mark.parametrize("case", sorted(_bad_mvnx_cases()))
def test_bad_mvnx_is_rejected_and_import_writes_nothing(case, tmp_path):
    text, message = _bad_mvnx_cases()[case]
    path = tmp_path / f"{case}.mvnx"
    path.write_text(text)
    with pytest.raises(ValueError, match=message) as err:
        read_mvnx(path, "screwing")
    assert str(path) in str(err.value)
    out = tmp_path / "out"
    with pytest.raises(ValueError, match=message):
        import_files([path], "screwing", out)
    assert files_under(out) == []


def _csv(tmp_path, name, rows, header="t,x,y,z"):
    path = tmp_path / name
    path.write_text(header + "\n" + "\n".join(",".join(str(v) for v in r) for r in rows) + "\n")
    return path


GOOD_ROWS = [[round(0.02 * i, 3), 0.1, -0.8 + 0.001 * i, 1.0] for i in range(100)]  # 50 Hz, 2 s


@pytest.mark.parametrize("case,rows,header,units,message", [
    ("nan", GOOD_ROWS[:5] + [[0.1, "nan", 0, 1]] + GOOD_ROWS[6:], "t,x,y,z", None, "line 7: field 'x'.*NaN/inf"),
    ("text", GOOD_ROWS[:3] + [[0.06, 0.1, "abc", 1]] + GOOD_ROWS[4:], "t,x,y,z", None, "line 5: field 'y': not a number"),
    ("fields", GOOD_ROWS[:9] + [[0.18, 0.1, 1]] + GOOD_ROWS[10:], "t,x,y,z", None, "line 11: 3 fields, expected 4"),
    ("duplicate", GOOD_ROWS[:20] + [GOOD_ROWS[19]] + GOOD_ROWS[21:], "t,x,y,z", None, "line 22: duplicate timestamp"),
    ("backwards", GOOD_ROWS[:30] + [[0.1, 0, 0, 1]] + GOOD_ROWS[31:], "t,x,y,z", None, "line 32: non-monotonic"),
    ("short", GOOD_ROWS[:4], "t,x,y,z", None, "too short"),
    ("short_span", GOOD_ROWS[:30], "t,x,y,z", None, "too short to use: 6 samples at dt = 0.1"),
    ("header", GOOD_ROWS, "time,x,y,z", None, "line 1: header"),
    ("units", GOOD_ROWS, "t,x,y,z", "furlong", "unknown units 'furlong'"),
])
def test_bad_csv_is_rejected_and_import_writes_nothing(tmp_path, case, rows, header, units, message):
    path = _csv(tmp_path, f"{case}.csv", rows, header)
    with pytest.raises(ValueError, match=message) as err:
        read_trajectory(path, "screwing", units=units)
    assert str(path) in str(err.value)
    good = _csv(tmp_path, "good.csv", GOOD_ROWS)
    out = tmp_path / "out"
    with pytest.raises(ValueError, match=message):
        import_files([good, path], "screwing", out, units=units)  # the good file is not written either
    assert files_under(out) == []


def test_bad_npz_and_unknown_action(tmp_path):
    np.savez(tmp_path / "flat.npz", positions=np.zeros((40, 2)), dt=0.1)
    with pytest.raises(ValueError, match=r"flat.npz: field 'positions' must have shape \(k, 3\)"):
        read_npz(tmp_path / "flat.npz", "screwing")
    bad = np.zeros((40, 3))
    bad[5, 2] = np.inf
    np.savez(tmp_path / "inf.npz", positions=bad, dt=0.1)
    with pytest.raises(ValueError, match="inf.npz: field 'positions': NaN/inf at sample 5"):
        read_npz(tmp_path / "inf.npz", "screwing")
    np.savez(tmp_path / "notime.npz", positions=np.zeros((40, 3)))
    with pytest.raises(ValueError, match="needs field 't'"):
        read_npz(tmp_path / "notime.npz", "screwing")
    good = _csv(tmp_path, "good.csv", GOOD_ROWS)
    with pytest.raises(ValueError, match="unknown action 'painting'"):
        import_files([good], "painting", tmp_path / "out")
    with pytest.raises(ValueError, match="unknown file type"):
        read_trajectory(_csv(tmp_path, "x.txt", GOOD_ROWS), "screwing")
    assert files_under(tmp_path / "out") == []


def test_bad_manifest_units(small, tmp_path):
    save_dataset(small, tmp_path / "ds")
    manifest = tmp_path / "ds" / "manifest.json"
    doc = json.loads(manifest.read_text())
    doc["units"]["position"] = "cm"
    manifest.write_text(json.dumps(doc))
    with pytest.raises(ValueError, match="manifest.json: field 'units': unknown units"):
        load_dataset(tmp_path / "ds")


def test_csv_and_npz_resample_and_round_trip(small, tmp_path):
    good = _csv(tmp_path, "fast.csv", [[r[0], r[1] * 100, r[2] * 100, r[3] * 100] for r in GOOD_ROWS])
    traj = read_csv(good, "screwing", units="cm")  # 50 Hz, centimetres
    assert len(traj) == 20 and traj.dt == 0.1
    np.testing.assert_allclose(traj.positions[:, 1], -0.8 + 0.001 * np.arange(20) * 5, atol=1e-12)
    ref = small.reference("rail_placing")
    write_csv(tmp_path / "ref.csv", ref)
    write_npz(tmp_path / "ref.npz", ref)
    for back in (read_csv(tmp_path / "ref.csv", "rail_placing"), read_npz(tmp_path / "ref.npz", "rail_placing")):
        assert np.array_equal(back.positions, ref.positions) and np.array_equal(back.phase, ref.phase)
    first = (tmp_path / "ref.npz").read_bytes()
    write_npz(tmp_path / "ref.npz", ref)
    assert (tmp_path / "ref.npz").read_bytes() == first  # byte-stable, unlike numpy.savez


def test_import_creates_and_extends_a_dataset(small, tmp_path):
    out = tmp_path / "mine"
    ref = small.reference("screwing")
    write_mvnx(tmp_path / "a.mvnx", ref)
    write_csv(tmp_path / "b.csv", small.split("screwing", "test")[0])
    first = import_files([tmp_path / "a.mvnx", tmp_path / "b.csv"], "screwing", out, split="train", subject=4)
    assert [(t.subject, t.trial) for t in first] == [(4, 1), (4, 2)]
    write_csv(tmp_path / "c.csv", small.split("screwing", "test")[1])
    second = import_files([tmp_path / "c.csv"], "screwing", out, split="train", subject=4)
    assert [(t.subject, t.trial) for t in second] == [(4, 3)]
    ds = load_dataset(out)
    assert len(ds.split("screwing", "train")) == 3 and ds.split("screwing", "train")[2].phase is not None
    np.testing.assert_allclose(ds.split("screwing", "train")[0].positions, ref.positions, atol=1e-12)


def test_importing_a_recording_twice_is_refused(small, tmp_path):
    out = tmp_path / "mine"
    write_csv(tmp_path / "b.csv", small.split("screwing", "test")[0])
    import_files([tmp_path / "b.csv"], "screwing", out, split="train")
    before = sorted(p.read_bytes() for p in out.rglob("*") if p.is_file())
    (tmp_path / "copy.csv").write_bytes((tmp_path / "b.csv").read_bytes())  # same data under another name
    with pytest.raises(ValueError, match=r"copy\.csv: the same recording is already imported as .*mine: "):
        import_files([tmp_path / "copy.csv"], "screwing", out, split="test")
    assert sorted(p.read_bytes() for p in out.rglob("*") if p.is_file()) == before  # nothing written
    write_csv(tmp_path / "c.csv", small.split("screwing", "test")[1])
    with pytest.raises(ValueError, match=r"c\.csv: the same recording is already imported as .*c\.csv"):
        import_files([tmp_path / "c.csv", tmp_path / "c.csv"], "screwing", out)  # one file given twice
    assert len(import_files([tmp_path / "c.csv"], "screwing", out)) == 1


def test_cli_info_json_generate_import_plot(tmp_path, capsys):
    assert main(["data", "info", "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert set(info) == {"rail_placing", "screw_placing", "screwing"}
    for per in info.values():
        assert {"reference", "train", "test"} <= set(per)
        assert per["reference"]["count"] == 1 and per["train"]["count"] == 15 and per["test"]["count"] == 24
        assert per["training"]["count"] == 20 and per["validation"]["count"] == 5
        assert all(set(v) == {"count", "mean_duration_s"} for v in per.values())
    assert info["screwing"]["training"]["mean_duration_s"] == pytest.approx(40, rel=0.1)

    out = tmp_path / "gen"
    assert main(["data", "generate", "--out", str(out), "--seed", "9", "--blunder-probability", "0"]) == 0
    assert main(["data", "info", "--data", str(out), "--json", str(tmp_path / "info.json")]) == 0
    assert json.loads((tmp_path / "info.json").read_text())["screwing"]["reference"]["count"] == 1
    assert main(["data", "info", str(out), "--json"]) == 0  # the old spelling: positional DIR, bare --json
    assert "deprecated; use --data" in capsys.readouterr().err
    assert load_dataset(out).meta["generator"]["config"]["blunder_probability"] == 0.0

    bad = _csv(tmp_path, "bad.csv", GOOD_ROWS[:3])
    assert main(["data", "import", str(bad), "--action", "screwing", "--out", str(tmp_path / "imp")]) == 2
    assert "too short" in capsys.readouterr().err
    assert files_under(tmp_path / "imp") == []
    assert main(["data", "import", str(bad), "--action", "nailing", "--out", str(tmp_path / "imp")]) == 2
    assert "unknown action 'nailing'" in capsys.readouterr().err

    mine = tmp_path / "mine"
    write_csv(tmp_path / "ref.csv", load_dataset(out).reference("screwing"))
    assert main(["data", "import", str(tmp_path / "ref.csv"), "--action", "screwing", "--split", "reference",
                 "--out", str(mine)]) == 0
    assert main(["data", "import", str(bad.with_name("good.csv")), "--action", "screwing",
                 "--out", str(mine)]) == 2  # no such file
    assert "no such file" in capsys.readouterr().err
    png = tmp_path / "fig6.png"
    assert main(["data", "plot", "--data", str(mine), "--out", str(png)]) == 0
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []  # no temporary files left
