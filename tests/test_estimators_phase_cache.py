"""The on-disk phase-stream cache: hits equal fresh computation; any change of estimator, parameters,
data, code or stream is a miss; broken entries and packs are recomputed; plug-ins and PACE_TWIN_CACHE=off
bypass it; packing at exit serves a fingerprint's streams from one file and loses none."""

import sys
from pathlib import Path

import numpy as np
import pytest

import pace_twin
from pace_twin.estimators import estimate_phases, make, phase_cache
from pace_twin.estimators.base import BaseEstimator


def _data(seed=0, n=40, d=3):
    rng = np.random.default_rng(seed)
    t = np.linspace(0, 1, n)
    ref = np.stack([np.sin(2 * np.pi * (k + 1) * t) for k in range(d)], axis=1)
    training = [ref[np.minimum(np.arange(n + 5 * k) * n // (n + 5 * k), n - 1)] + 0.02 * rng.normal(size=(n + 5 * k, d))
                for k in range(4)]
    streams = [ref + 0.03 * rng.normal(size=ref.shape), training[1][::-1].copy()]
    return ref, training, streams


def _prepared(name, ref, training, dt=0.1, **params):
    est = make(name, action="rail_placing", **params)
    est.prepare(ref, training, dt)
    return est


def _entries(tmp_path):
    return sorted((tmp_path / "pace-twin-cache" / "phases").rglob("*.f64"))


def _packs(tmp_path):
    return sorted((tmp_path / "pace-twin-cache" / "phases").rglob(phase_cache.PACK_NAME))


def _new_process(monkeypatch):
    """This process's cache state as a fresh process has it: no pack read, nothing pending."""
    monkeypatch.setattr(phase_cache, "_PACKS", {})


class Counting(BaseEstimator):
    """A plug-in that counts its updates (it must never be served from the cache)."""

    name = "counting"

    def _prepare(self, reference, training, dt):
        self.calls = 0

    def _start(self):
        pass

    def _update(self, sample):
        self.calls += 1
        return 0.5


@pytest.mark.parametrize("name", ["oe-dtw-eu", "os-dtw-wp", "os-dtw-multi"])
def test_hits_equal_fresh_computation_and_skip_the_estimator(name, tmp_path, monkeypatch):
    ref, training, streams = _data()
    first = estimate_phases(_prepared(name, ref, training), streams)
    assert len(_entries(tmp_path)) == 2
    est = _prepared(name, ref, training)
    monkeypatch.setattr(type(est), "update_many", lambda self, s: pytest.fail("computed despite a cache hit"))
    again = estimate_phases(est, streams)
    for a, b in zip(first, again):
        np.testing.assert_array_equal(a, b)


def test_any_change_is_a_miss(tmp_path, monkeypatch):
    ref, training, streams = _data()
    base = estimate_phases(_prepared("os-dtw-wp", ref, training, gamma=0.5, window=10), streams)
    fp = phase_cache.estimator_fingerprint(_prepared("os-dtw-wp", ref, training, gamma=0.5, window=10))
    other_ref = ref.copy()
    other_ref[3, 1] += 1e-9
    changed = {
        "gamma": _prepared("os-dtw-wp", ref, training, gamma=0.5000001, window=10),
        "window": _prepared("os-dtw-wp", ref, training, gamma=0.5, window=11),
        "estimator": _prepared("oe-dtw-wp", ref, training, window=10),
        "reference": _prepared("os-dtw-wp", other_ref, training, gamma=0.5, window=10),
        "training": _prepared("os-dtw-wp", ref, training[:3], gamma=0.5, window=10),
        "dt": _prepared("os-dtw-wp", ref, training, dt=0.05, gamma=0.5, window=10),
    }
    retuned = _prepared("os-dtw-wp", ref, training, gamma=0.5, window=10)
    retuned.gamma = 0.25  # an attribute changed after construction (params still says 0.5)
    changed["attribute"] = retuned
    fps = {k: phase_cache.estimator_fingerprint(e) for k, e in changed.items()}
    assert fp not in fps.values() and len(set(fps.values())) == len(fps)
    # changed after its fingerprint was taken (and memoised): a new fingerprint too
    later = _prepared("os-dtw-wp", ref, training, gamma=0.5, window=10)
    assert phase_cache.estimator_fingerprint(later) == fp
    later.gamma = 0.25
    assert phase_cache.estimator_fingerprint(later) == fps["attribute"]
    later.gamma = 0.5
    later.params["gamma"] = 0.75  # the parameters changed in place
    assert phase_cache.estimator_fingerprint(later) not in (fp, *fps.values())
    later.params["gamma"] = 0.5
    assert phase_cache.estimator_fingerprint(later) == fp
    # the metric: Euclidean and squared Euclidean can give different phases, so they must never share entries
    # (before 1bbb850 they had one fingerprint, and whichever ran first served the other)
    eu, sq = (make("os-dtw-eu", action="rail_placing") for _ in range(2))
    eu.metric, eu._metric = "euclidean", "euclidean"
    sq.metric, sq._metric = "sqeuclidean", "sqeuclidean"
    for e in (eu, sq):
        e.prepare(ref, training, 0.1)
    assert phase_cache.estimator_fingerprint(eu) != phase_cache.estimator_fingerprint(sq)
    # a different stream (one sample moved) is its own entry
    moved = streams[0].copy()
    moved[-1, 0] += 1e-12
    n_before = len(_entries(tmp_path))
    estimate_phases(_prepared("os-dtw-wp", ref, training, gamma=0.5, window=10), [moved])
    assert len(_entries(tmp_path)) == n_before + 1
    # the code: a new code version is a new fingerprint
    monkeypatch.setattr(phase_cache, "code_version", lambda: "another-version")
    assert phase_cache.estimator_fingerprint(_prepared("os-dtw-wp", ref, training, gamma=0.5, window=10)) != fp
    np.testing.assert_array_equal(base[0], estimate_phases(_prepared("os-dtw-wp", ref, training, gamma=0.5,
                                                                      window=10), streams)[0])


def _flip_last_payload_byte(data: bytes) -> bytes:
    # the lowest mantissa byte of the last phase: still a finite value in [0, 1], only the checksum can tell
    return data[:-8] + bytes([data[-8] ^ 0x01]) + data[-7:]


@pytest.mark.parametrize("damage", ["truncated", "empty", "longer", "one bit", "values", "old format",
                                    "another stream's entry", "header only"])
def test_a_damaged_entry_is_a_miss_and_is_rewritten(damage, tmp_path, monkeypatch):
    ref, training, streams = _data(1)
    good = estimate_phases(_prepared("os-dtw-eu", ref, training), streams)
    entries = {e.read_bytes(): e for e in _entries(tmp_path)}
    first = next(e for data, e in entries.items() if len(data) == phase_cache._HEADER + 8 * len(streams[0]))
    other = next(e for e in entries.values() if e != first)
    data = first.read_bytes()
    damaged = {"truncated": data[:-3], "empty": b"", "longer": data + b"\0" * 8,
               "one bit": _flip_last_payload_byte(data),
               "values": data[:phase_cache._HEADER] + np.full(len(streams[0]), np.nan).tobytes(),
               "old format": good[0].tobytes(),  # the raw float64 entries of the first version of the cache
               "another stream's entry": other.read_bytes()[:len(data)],
               "header only": data[:phase_cache._HEADER]}[damage]
    first.write_bytes(damaged)
    fp = phase_cache.estimator_fingerprint(_prepared("os-dtw-eu", ref, training))
    assert phase_cache.cached_phases(fp, streams[0]) is None
    assert phase_cache.cached_phases(fp, streams[1]) is not None  # the undamaged entry is still a hit
    again = estimate_phases(_prepared("os-dtw-eu", ref, training), streams)
    for a, b in zip(good, again):
        np.testing.assert_array_equal(a, b)
    assert first.read_bytes() == data  # rewritten whole


def test_writes_are_staged_then_renamed(tmp_path, monkeypatch):
    """An entry appears whole or not at all: the phases are written to a temporary file beside it and
    renamed; a rename that fails leaves neither the entry nor the temporary file."""
    import os

    ref, training, streams = _data(6)
    renames = []
    real_replace = os.replace

    def failing_replace(src, dst):
        renames.append((Path(src), Path(dst)))
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(os, "replace", failing_replace)
    monkeypatch.setattr(phase_cache, "_WARNED", False)
    with pytest.warns(UserWarning, match="not writable"):
        got = estimate_phases(_prepared("os-dtw-eu", ref, training), streams)
    assert [d.suffix for _, d in renames] == [".f64", ".f64"] and all(s.parent == d.parent for s, d in renames)
    assert not [p for p in (tmp_path / "pace-twin-cache").rglob("*") if p.is_file()]  # no entry, no temporary
    monkeypatch.setattr(os, "replace", real_replace)
    again = estimate_phases(_prepared("os-dtw-eu", ref, training), streams)
    for a, b in zip(got, again):
        np.testing.assert_array_equal(a, b)
    assert len(_entries(tmp_path)) == 2


def test_plug_ins_and_a_disabled_cache_bypass_it(tmp_path, monkeypatch):
    ref, training, streams = _data(2)
    plug = Counting()
    plug.prepare(ref, training, 0.1)
    assert phase_cache.estimator_fingerprint(plug) is None
    estimate_phases(plug, streams)
    estimate_phases(plug, streams)
    assert plug.calls == 2 * sum(len(s) for s in streams) and _entries(tmp_path) == []
    for value in ("off", "0", ""):
        monkeypatch.setenv("PACE_TWIN_CACHE", value)
        assert phase_cache.cache_dir() is None
        estimate_phases(_prepared("oe-dtw-eu", ref, training), streams)
    assert _entries(tmp_path) == []


def test_default_folder_is_the_user_cache_not_the_package(monkeypatch, tmp_path):
    monkeypatch.delenv("PACE_TWIN_CACHE")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    folder = phase_cache.cache_dir()
    package = Path(pace_twin.__file__).resolve().parent
    assert package not in folder.resolve().parents
    if sys.platform not in ("win32", "darwin"):
        assert folder == tmp_path / "xdg" / "pace-twin" / "phases"


def test_unwritable_folder_warns_once_and_still_returns_phases(tmp_path, monkeypatch):
    ref, training, streams = _data(3)
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    monkeypatch.setenv("PACE_TWIN_CACHE", str(blocker))
    monkeypatch.setattr(phase_cache, "_WARNED", False)
    with pytest.warns(UserWarning, match="phase-stream cache .*not writable"):
        got = estimate_phases(_prepared("oe-dtw-eu", ref, training), streams)
    monkeypatch.setenv("PACE_TWIN_CACHE", "off")
    want = estimate_phases(_prepared("oe-dtw-eu", ref, training), streams)
    for a, b in zip(got, want):
        np.testing.assert_array_equal(a, b)


def test_the_fingerprint_follows_prepare_not_the_callers_arrays():
    ref, training, streams = _data(4)
    est = _prepared("os-dtw-eu", ref, training)
    fp = phase_cache.estimator_fingerprint(est)
    ref[:] += 1.0  # the caller's arrays change after prepare: the estimator kept its own copies
    training[0][:] = 0.0
    assert phase_cache.estimator_fingerprint(est) == fp
    est.prepare(ref, training, 0.1)  # prepared again on the changed data: a new fingerprint
    assert phase_cache.estimator_fingerprint(est) != fp


@pytest.mark.parametrize("name", ["oe-dtw-eu", "oe-dtw-wp", "os-dtw-eu", "os-dtw-wp"])
def test_a_batch_of_streams_equals_one_update_many_each(name, monkeypatch):
    monkeypatch.setenv("PACE_TWIN_CACHE", "off")
    ref, training, streams = _data(5)
    streams = [*streams, streams[0][:7], streams[1][::2].copy()]
    est = _prepared(name, ref, training)
    batch = estimate_phases(est, streams)
    for s, got in zip(streams, batch):
        est.start()
        np.testing.assert_array_equal(got, est.update_many(s))
    # a bad stream in the batch: the estimator's own error, as without the batch
    with pytest.raises(ValueError, match=rf"{name}.update_many: samples: expected finite values, row 2"):
        estimate_phases(est, [streams[0], np.vstack([streams[1][:2], [[np.nan, 0.0, 0.0]]])])
    with pytest.raises(ValueError, match=rf"{name}.update_many: samples: expected shape"):
        estimate_phases(est, [streams[0], streams[1][:, :2]])
    with pytest.raises(ValueError, match=rf"{name}.update_many: samples: expected a .* array of real numbers"):
        estimate_phases(est, [streams[0], streams[1] + 1e-3j])


def test_a_process_served_by_the_cache_never_imports_numba(tmp_path):
    """Naming the estimator, preparing it and reading every stream from the cache loads no kernel: a fresh
    `pace-twin train` with the cache filled does not pay numba's import (0.4 s)."""
    import os
    import subprocess

    script = (
        "import sys\n"
        f"sys.path.insert(0, {str(Path(__file__).parent)!r})\n"
        "from test_estimators_phase_cache import _data, _prepared\n"
        "from pace_twin.estimators import estimate_phases\n"
        "ref, training, streams = _data()\n"
        "phases = estimate_phases(_prepared('os-dtw-wp', ref, training), streams)\n"
        "print('numba' in sys.modules, sum(float(p.sum()) for p in phases))\n"
    )
    env = {**os.environ, "PYTHONPATH": str(Path(pace_twin.__file__).parents[1])}
    ref, training, streams = _data()
    expected = sum(float(p.sum()) for p in estimate_phases(_prepared("os-dtw-wp", ref, training), streams))
    out = subprocess.run([sys.executable, "-c", script], env=env, capture_output=True, text=True, check=True)
    numba_loaded, total = out.stdout.split()
    assert numba_loaded == "False", out.stdout
    assert float(total) == expected


def _forbid_computing(monkeypatch):
    """Any phase computed by a single-reference DTW estimator fails the test: only cache hits pass."""
    from pace_twin.estimators.builtin import OnlineDTWEstimator

    monkeypatch.setattr(OnlineDTWEstimator, "_update_many", lambda self, s: pytest.fail("computed despite a cache hit"))
    monkeypatch.setattr(OnlineDTWEstimator, "_batch_phases", lambda self, s: pytest.fail("computed despite a cache hit"))


def test_training_the_suites_and_tuning_share_one_cache(tmp_path, monkeypatch):
    """`PaceAssembly-v0`'s phase streams (training), the suites' evaluation (on a dataset limited as the suites
    limit it) and the tuning objective key the same stream alike: what one of them computed, the others read."""
    from pace_twin.bench._common import fitted_predictors, limited
    from pace_twin.data import builtin_dataset
    from pace_twin.envs._phase import PhaseStreams
    from pace_twin.estimators import evaluate_phase
    from pace_twin.estimators.preparation import prepared
    from pace_twin.estimators.tuning import tuning_objective

    ds, action, name = builtin_dataset(), "screw_placing", "os-dtw-wp"
    demo = ds.split(action, "test")[0]
    # training: the environment replays test demonstration 0 at its own length (its own samples, unchanged)
    env_phases = PhaseStreams(ds, "test", name).stream(action, 0, len(demo))
    assert len(_entries(tmp_path)) == 1
    suite = limited(ds, action, 3)
    evaluate_phase(name, suite, action, split="test")  # the phase suite: 3 test trajectories, one already there
    assert len(_entries(tmp_path)) == 3
    fitted_predictors(prepared(name, suite, action), action, suite, name)  # the completion suite's fit
    n_suites = len(_entries(tmp_path))
    assert n_suites == 3 + len(ds.split(action, "training"))
    objective = tuning_objective(name, ds, action)
    mse, _ = objective({"gamma": 0.5, "window": 10})
    n_tuned = len(_entries(tmp_path))
    assert n_tuned > n_suites  # leave-one-subject-out estimators: prepared on other data, their own keys

    # now everything again from a cold process state, with computing forbidden: all hits, same numbers
    import pace_twin.estimators.preparation as preparation

    monkeypatch.setattr(preparation, "_CACHE", type(preparation._CACHE)())
    _forbid_computing(monkeypatch)
    np.testing.assert_array_equal(PhaseStreams(ds, "test", name).stream(action, 0, len(demo)), env_phases)
    est = prepared(name, suite, action)
    from pace_twin.estimators import estimate_phases

    np.testing.assert_array_equal(estimate_phases(est, [demo.positions])[0], env_phases)
    evaluate_phase(name, suite, action, split="test")
    fitted_predictors(est, action, suite, name)
    assert objective({"gamma": 0.5, "window": 10})[0] == mse
    assert len(_entries(tmp_path)) == n_tuned
    with pytest.raises(pytest.fail.Exception, match="computed despite a cache hit"):  # a new parameter: a miss
        objective({"gamma": 0.5, "window": 11})


def test_packing_serves_a_fingerprints_streams_from_one_file(tmp_path, monkeypatch):
    """At exit (``flush``) the loose entries become one pack per fingerprint; a fresh process reads every
    stream from it, computing none; a stream computed later is merged into the same pack."""
    ref, training, streams = _data(7)
    names = ("os-dtw-wp", "oe-dtw-eu")
    first = {name: estimate_phases(_prepared(name, ref, training), streams) for name in names}
    assert len(_entries(tmp_path)) == 4 and _packs(tmp_path) == []
    phase_cache.flush()
    assert _entries(tmp_path) == [] and len(_packs(tmp_path)) == 2
    _new_process(monkeypatch)
    more = streams[0][::2].copy()
    with monkeypatch.context() as m:
        _forbid_computing(m)
        for name in names:
            for a, b in zip(first[name], estimate_phases(_prepared(name, ref, training), streams)):
                np.testing.assert_array_equal(a, b)
        # a changed estimator misses even with the pack there
        assert phase_cache.cached_phases(phase_cache.estimator_fingerprint(
            _prepared("os-dtw-wp", ref, training, gamma=0.31)), streams[0]) is None
        assert phase_cache.cached_phases(phase_cache.estimator_fingerprint(_prepared("os-dtw-wp", ref, training)),
                                         more) is None
    late = estimate_phases(_prepared("os-dtw-wp", ref, training), [more])[0]
    assert len(_entries(tmp_path)) == 1
    phase_cache.flush()
    assert _entries(tmp_path) == [] and len(_packs(tmp_path)) == 2
    _new_process(monkeypatch)
    _forbid_computing(monkeypatch)
    got = estimate_phases(_prepared("os-dtw-wp", ref, training), [*streams, more])
    for a, b in zip([*first["os-dtw-wp"], late], got):
        np.testing.assert_array_equal(a, b)


def test_packers_lose_no_entry(tmp_path, monkeypatch):
    """Two processes computing streams of one fingerprint both pack at exit: the pack holds both sets; loose
    entries a killed process never packed are merged by the next packer."""
    ref, training, streams = _data(8)
    extra = [streams[0][::2].copy(), streams[1][::3].copy()]
    est = _prepared("os-dtw-eu", ref, training)
    want = estimate_phases(est, [*streams, *extra], names=None)
    _new_process(monkeypatch)  # process A computed streams[0]
    for path in _entries(tmp_path):
        path.unlink()
    estimate_phases(_prepared("os-dtw-eu", ref, training), streams[:1])
    a_state = phase_cache._PACKS
    _new_process(monkeypatch)  # process B computed streams[1], and packed first
    estimate_phases(_prepared("os-dtw-eu", ref, training), streams[1:2])
    phase_cache.flush()
    monkeypatch.setattr(phase_cache, "_PACKS", a_state)  # then A packs
    phase_cache.flush()
    _new_process(monkeypatch)  # a killed process left extra[0] loose; C computes extra[1] and packs
    estimate_phases(_prepared("os-dtw-eu", ref, training), extra[:1])
    _new_process(monkeypatch)
    estimate_phases(_prepared("os-dtw-eu", ref, training), extra[1:])
    phase_cache.flush()
    assert _entries(tmp_path) == [] and len(_packs(tmp_path)) == 1
    _new_process(monkeypatch)
    _forbid_computing(monkeypatch)
    for a, b in zip(want, estimate_phases(_prepared("os-dtw-eu", ref, training), [*streams, *extra])):
        np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize("damage", ["truncated", "empty", "longer", "one bit", "values", "loose entry's format",
                                    "another fingerprint's pack", "header only", "index past the end"])
def test_a_damaged_pack_is_a_miss_and_is_rewritten(damage, tmp_path, monkeypatch):
    ref, training, streams = _data(9)
    good = estimate_phases(_prepared("os-dtw-eu", ref, training), streams)
    estimate_phases(_prepared("os-dtw-wp", ref, training), streams)
    phase_cache.flush()
    fp = phase_cache.estimator_fingerprint(_prepared("os-dtw-eu", ref, training))
    pack = next(p for p in _packs(tmp_path) if p.parent.name == fp)
    other = next(p for p in _packs(tmp_path) if p != pack)
    data = pack.read_bytes()
    head = len(phase_cache.PACK_MAGIC) + phase_cache._CHECKSUM
    nan = np.full((len(data) - head - 8 - 2 * phase_cache._INDEX.itemsize) // 8, np.nan).tobytes()
    damaged = {"truncated": data[:-3], "empty": b"", "longer": data + b"\0" * 8,
               "one bit": _flip_last_payload_byte(data),
               "values": data[:len(data) - len(nan)] + nan,
               "loose entry's format": phase_cache.MAGIC + data[len(phase_cache.MAGIC):],
               "another fingerprint's pack": other.read_bytes(),
               "header only": data[:head],
               "index past the end": data[:head] + (10**6).to_bytes(8, "little") + data[head + 8:]}[damage]
    pack.write_bytes(damaged)
    _new_process(monkeypatch)
    assert all(phase_cache.cached_phases(fp, s) is None for s in streams)
    again = estimate_phases(_prepared("os-dtw-eu", ref, training), streams)  # recomputed, equal
    for a, b in zip(good, again):
        np.testing.assert_array_equal(a, b)
    phase_cache.flush()
    assert pack.read_bytes() == data  # rewritten whole


def test_pack_keys_are_the_whole_digests():
    """Stream digests ending in zero bytes keep them (a fixed-width bytes field would strip them)."""
    rng = np.random.default_rng(0)
    entries = {bytes(15) + b"\0": rng.random(3), b"\x07" + bytes(15): rng.random(5), bytes(range(16)): np.empty(0)}
    name = "f" * 32 + "/" + phase_cache.PACK_NAME
    recipes = {bytes(16): bytes(15) + b"\0", b"\1" * 16: b"\2" * 16}  # the second names no entry: dropped
    index, kept, payload = phase_cache._parse_pack(phase_cache._pack_bytes(name, entries, recipes), name)
    assert set(index) == set(entries) and kept == {bytes(16): bytes(15) + b"\0"}
    for digest, phases in entries.items():
        offset, length = index[digest]
        np.testing.assert_array_equal(payload[offset:offset + length], phases)


def test_the_environments_recipes_serve_their_streams_and_follow_the_data(tmp_path, monkeypatch):
    """PaceAssembly-v0's streams are also recorded under their recipe (demonstration, length, stretching
    code): a new process finds them without stretching; a changed demonstration, length or stretching code
    is another recipe; a recipe is only as good as its entry (a damaged pack serves neither)."""
    from pace_twin.data import builtin_dataset
    from pace_twin.envs import _phase
    from pace_twin.envs._phase import PhaseStreams

    ds, action = builtin_dataset(), "rail_placing"
    demo = ds.split(action, "test")[1]
    n = len(demo) + 17
    want = PhaseStreams(ds, "test", "os-dtw-eu").stream(action, 1, n)
    np.testing.assert_array_equal(want, estimate_phases(PhaseStreams(ds, "test", "os-dtw-eu")._estimators[action],
                                                        [_phase.stretch(demo.positions, n)])[0])
    phase_cache.flush()
    _new_process(monkeypatch)
    with monkeypatch.context() as m:
        _forbid_computing(m)
        m.setattr(_phase, "stretch", lambda *a: pytest.fail("stretched despite a recipe hit"))
        np.testing.assert_array_equal(PhaseStreams(ds, "test", "os-dtw-eu").stream(action, 1, n), want)
        est = PhaseStreams(ds, "test", "os-dtw-eu")._estimators[action]
        fp = phase_cache.estimator_fingerprint(est)
        recipe = phase_cache.recipe_digest(phase_cache.recipe_digest("stretch", _phase._stretch_code(), demo.positions), n)
        assert phase_cache.cached_recipe(fp, recipe) is not None
        moved = demo.positions.copy()
        moved[4, 2] += 1e-12
        for other in (phase_cache.recipe_digest(phase_cache.recipe_digest("stretch", _phase._stretch_code(), moved), n),
                      phase_cache.recipe_digest(phase_cache.recipe_digest("stretch", _phase._stretch_code(),
                                                                          demo.positions), n + 1),
                      phase_cache.recipe_digest(phase_cache.recipe_digest("stretch", "other code", demo.positions), n)):
            assert phase_cache.cached_recipe(fp, other) is None
    pack = next(p for p in _packs(tmp_path) if p.parent.name == fp)
    pack.write_bytes(_flip_last_payload_byte(pack.read_bytes()))
    _new_process(monkeypatch)
    assert phase_cache.cached_recipe(fp, recipe) is None
    np.testing.assert_array_equal(PhaseStreams(ds, "test", "os-dtw-eu").stream(action, 1, n), want)  # recomputed
    with pytest.raises(TypeError, match="recipe_digest"):
        phase_cache.recipe_digest(1.5)
