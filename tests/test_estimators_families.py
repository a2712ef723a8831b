"""The estimator families beyond the paper (``hmm-phase``, ``promp-phase``, ``gru-phase``): the checker,
determinism, confidence, and a real margin over the time-only baseline on the default test split.

Margin: on every task of the built-in data, each new estimator's mean phase MSE (exact truth, test
split) is at most 0.75 x that of ``nominal`` (measured 2026-12-16: hmm-phase 0.09-0.34 x, promp-phase
0.16-0.61 x, gru-phase 0.07-0.41 x).
"""

import numpy as np
import pytest

import pace_twin.estimators as E
from pace_twin.data import builtin_dataset

FAMILIES = ["hmm-phase", "promp-phase", "gru-phase"]
MARGIN = 0.75


@pytest.fixture(scope="module")
def nominal_mse():
    ds = builtin_dataset()
    return {a: E.mean_phase_mse(E.evaluate_phase("nominal", ds, a))["overall"] for a in ds.actions}


@pytest.mark.parametrize("name", FAMILIES)
def test_passes_the_checker_and_is_listed(name):
    assert name in E.available()
    report = E.check_estimator(name, raise_on_error=False)
    assert report.passed, str(report)


@pytest.mark.parametrize("name", FAMILIES)
def test_beats_the_time_only_baseline_on_the_test_split(name, nominal_mse):
    ds = builtin_dataset()
    for action, base in nominal_mse.items():
        mse = E.mean_phase_mse(E.evaluate_phase(name, ds, action))["overall"]
        assert mse <= MARGIN * base, f"{name} on {action}: MSE {mse:.4g} vs nominal {base:.4g}"


def test_hmm_confidence_is_meaningful_its_confident_steps_are_the_accurate_ones():
    ds = builtin_dataset()
    for action in ds.actions:
        est = E.make("hmm-phase", action=action)
        est.prepare(ds.reference(action).positions, [t.positions for t in ds.split(action, "training")], ds.dt)
        conf, err = [], []
        for traj in ds.split(action, "test"):
            est.start()
            for x, truth in zip(traj.positions, traj.phase):
                err.append((est.update(x) - truth) ** 2)
                conf.append(est.confidence)
        conf, err = np.array(conf), np.array(err)
        high = conf > np.median(conf)
        assert err[high].mean() < 0.9 * err[~high].mean(), action


def test_hmm_posterior_is_a_distribution():
    est = E.make("hmm-phase")
    ref, training, a, _, _ = E.check.synthetic_streams()
    est.prepare(ref, training, 0.1)
    est.start()
    assert est.posterior is None
    tau = [est.update(x) for x in a[:20]]
    phase, rate = est.posterior
    assert phase.sum() == pytest.approx(1.0) and rate.sum() == pytest.approx(1.0)
    assert tau[-1] == pytest.approx(float(phase @ est.phases))


def test_gru_training_is_deterministic_for_a_seed():
    from pace_twin.estimators.learned import train

    kwargs = dict(epochs=2, actions=("screwing",), max_sequences=3, hidden=8)
    a, b = train(None, seed=3, **kwargs), train(None, seed=3, **kwargs)
    c = train(None, seed=4, **kwargs)
    assert all(np.array_equal(a["weights"][k], b["weights"][k]) for k in a["weights"])
    assert not np.array_equal(a["weights"]["w_hh"], c["weights"]["w_hh"])


def test_gru_inference_one_sample_at_a_time_equals_torch_and_the_weights_have_provenance():
    import json

    import torch

    from pace_twin.estimators.learned import PROVENANCE, Featuriser

    ds = builtin_dataset()
    est = E.make("gru-phase")
    ref = ds.reference("rail_placing")
    est.prepare(ref.positions, [t.positions for t in ds.split("rail_placing", "training")], ds.dt)
    stream = ds.split("rail_placing", "test")[0].positions
    est.start()
    ours = np.array([est.update(x) for x in stream])
    w = est._w
    gru = torch.nn.GRU(w["w_ih"].shape[1], est.hidden, batch_first=True).double()
    with torch.no_grad():
        for name, key in (("weight_ih_l0", "w_ih"), ("weight_hh_l0", "w_hh"), ("bias_ih_l0", "b_ih"),
                          ("bias_hh_l0", "b_hh")):
            getattr(gru, name).copy_(torch.from_numpy(w[key]))
        feats = est._features.many(stream)
        assert isinstance(est._features, Featuriser)
        h, _ = gru(torch.from_numpy(feats)[None])
        theirs = torch.sigmoid(h[0] @ torch.from_numpy(w["w_out"]).T + torch.from_numpy(w["b_out"]))[:, 0].numpy()
    assert np.allclose(ours, theirs, atol=1e-9)
    prov = json.loads(PROVENANCE.read_text())
    assert prov["seed"] == 0 and prov["split"] == "training" and prov["seconds"] < 300 and prov["command"]
