"""``prepared``: the one way to prepare an estimator for (dataset, action), cached by the data's content."""

import copy
import dataclasses

import numpy as np

import pace_twin.estimators as E
from pace_twin.data import Dataset, builtin_dataset
from pace_twin.estimators import preparation

ACTION = "rail_placing"


def _phases(est, stream):
    return E.estimate_phases(est, [stream])[0]


def _shifted_reference(ds, dz):
    """``ds`` with the reference of ACTION moved ``dz`` m up (everything else the same trajectories)."""
    splits = {}
    for split, traj in ds.trajectories():
        if split == "reference" and traj.action == ACTION:
            traj = dataclasses.replace(traj, positions=traj.positions + np.array([0.0, 0.0, dz]))
        splits.setdefault(traj.action, {}).setdefault(split, []).append(traj)
    return Dataset(splits, meta=ds.meta)


def test_prepared_equals_a_manual_prepare_and_each_call_gets_its_own_copy():
    ds = builtin_dataset()
    ref, training = ds.reference(ACTION), ds.split(ACTION, "training")
    manual = E.make("os-dtw-eu", action=ACTION)
    manual.prepare(ref.positions, [t.positions for t in training], ref.dt)
    a, b = E.prepared("os-dtw-eu", ds, ACTION), E.prepared("os-dtw-eu", ds, ACTION)
    assert a is not b
    stream = ds.split(ACTION, "test")[0].positions
    expected = _phases(manual, stream)
    a.start()
    for x in stream[: len(stream) // 2]:
        a.update(x)  # a's online state is not b's
    np.testing.assert_array_equal(_phases(b, stream), expected)
    np.testing.assert_array_equal(_phases(a, stream), expected)


def test_cache_is_keyed_by_the_data_not_by_the_dataset_object():
    ds = builtin_dataset()
    E.prepared("os-dtw-wp", ds, ACTION)
    size = len(preparation._CACHE)
    same = copy.deepcopy(ds)  # another object holding the same data: a hit
    E.prepared("os-dtw-wp", same, ACTION)
    assert len(preparation._CACHE) == size
    other = _shifted_reference(ds, 0.01)  # other data: a miss, prepared on its own reference
    assert other.fingerprint() != ds.fingerprint() and same.fingerprint() == ds.fingerprint()
    est = E.prepared("os-dtw-wp", other, ACTION)
    assert len(preparation._CACHE) == size + 1
    np.testing.assert_array_equal(est.reference, other.reference(ACTION).positions)
    fresh = E.prepared("os-dtw-wp", _shifted_reference(ds, 0.02), ACTION, cache=False)  # keeps nothing
    assert len(preparation._CACHE) == size + 1
    np.testing.assert_array_equal(fresh.reference, ds.reference(ACTION).positions + [0.0, 0.0, 0.02])
