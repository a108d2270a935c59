"""Every bound says what it assumes: invariance of D, noise origin, l_g, per-row bars, curves that
hold while their assumptions do, and model files whose certificates are re-derived."""

import numpy as np
import pytest

from lipfit.bounds.invariance import box_invariance
from lipfit.bounds.stage import bound_model
from lipfit.data.dataset import make_dataset
from lipfit.data.sampling import plan_sample, sample
from lipfit.domain import Box
from lipfit.dynamics.integrators import rk4
from lipfit.fitting.stage import fit
from lipfit.systems.registry import evaluate, registered_systems

from tests.helpers import edit_h5


def _invariance(name):
    s = registered_systems()[name]
    return box_invariance(lambda p: evaluate(s, p), s.domain, s.known_lipschitz(s.domain),
                          jacobian=s.jacobian if s.affine_jacobian else None, rational_field=s.func)


def _trajectories(field, x0, t_final=4.0, dt=0.01):
    t = np.linspace(0, t_final, 11)  # the times at which `bound` reports its curves
    return t, rk4(field, x0, t_final, dt, t).x


def test_face_test_proves_the_paper_box_invariant_and_finds_the_pendulum_leak():
    assert _invariance("paper")["status"] == "proven"
    s = registered_systems()["paper"]
    rng = np.random.default_rng(0)
    x0 = s.domain.lo + rng.random((300, 3)) * s.domain.widths
    _, x = _trajectories(lambda p: evaluate(s, p), x0)
    assert np.all(s.domain.contains(x.reshape(-1, 3), atol=1e-9))
    leak = _invariance("pendulum")
    assert leak["status"] == "violated" and leak["face"].startswith("x1 = 3.14")
    p = registered_systems()["pendulum"]
    _, x = _trajectories(lambda q: evaluate(p, q), np.array([leak["point"]]), 0.1)
    assert not np.all(p.domain.contains(x.reshape(-1, 2)))  # the trajectory through it leaves D


def test_face_test_on_fields_it_can_and_cannot_decide():
    box = Box.from_arrays([-1.0, -1.0], [1.0, 1.0])
    inward = box_invariance(lambda p: -p, box, 1.0)  # strictly inward away from the corners' tangency
    assert inward["status"] in ("proven", "unknown")
    exact = box_invariance(lambda p: -p, box, 1.0, jacobian=lambda p: np.broadcast_to(-np.eye(2), (len(p), 2, 2)),
                           rational_field=lambda p: -p)
    assert exact["status"] == "proven"
    tangent = box_invariance(lambda p: np.stack([np.zeros(len(p)), -p[:, 1]], axis=1), box, 1.0)
    assert tangent["status"] == "unknown"  # x1' = 0: tangent to the faces x1 = +-1, not decidable by margins
    no_constant = box_invariance(lambda p: -p, box, None)
    assert no_constant["status"] == "unknown" and "Lipschitz" in no_constant["reason"]


def test_gronwall_curve_is_labelled_by_the_face_test():
    ds = sample(plan_sample(None, "pendulum", False, None, 60, "uniform", None, 0))
    b = bound_model(fit(ds, "kirszbraun"))
    gron = b["simulation"]["curves"]["gronwall"]
    assert not gron["certified"] and "true trajectories" in gron["not_certified_because"]
    assert "violated" in gron["not_certified_because"]
    assert b["certified"]  # the sup bound itself needs no invariance
    paper = bound_model(fit(sample(plan_sample(None, "paper", False, None, 60, "uniform", None, 0)), "midpoint"),
                        gain=3.0)
    sim = paper["simulation"]
    assert sim["curves"]["gronwall"]["certified"]
    # the minimum carries every curve's assumptions
    union = set(sim["minimum_labels"]["assumes"])
    for c in sim["curves"].values():
        assert set(c["assumes"]) <= union
        assert len(c["assumes"]) >= 4  # l_f, l_g, noise, and at least one about trajectories
    assert sim["minimum_labels"]["certified"] == all(c["certified"] for c in sim["curves"].values())
    certified = [c["values"] for c in sim["curves"].values() if c["certified"]]
    assert sim["minimum_certified"] == list(np.minimum.reduce(certified))


def test_curves_are_never_below_the_error_of_simulated_learned_models():
    """Groenwall and gain curves against trajectories of a learned model and of the truth, on the
    paper's system, for starts whose trajectories stay in D (the curves' assumptions)."""
    from lipfit.bounds.stage import _contraction
    from lipfit.fitting.backend import load_predictor

    s = registered_systems()["paper"]
    ds = sample(plan_sample(None, "paper", False, 3, 150, "uniform", None, 0))
    for method in ("midpoint", "kirszbraun"):
        rec = fit(ds, method)
        pred = load_predictor(rec)
        contraction = _contraction("paper", s.domain)
        b = bound_model(rec, gain=contraction.gain, t_final=4.0)
        curves = b["simulation"]["curves"]
        rng = np.random.default_rng(1)
        x0 = s.domain.lo + (0.1 + 0.8 * rng.random((60, 3))) * s.domain.widths
        # dt = 0.04: integration errors ~2e-7, far below the curves' margins, at a quarter of the
        # Kirszbraun evaluations of dt = 0.01
        t, xf = _trajectories(pred.predict, x0, dt=0.04)
        _, xg = _trajectories(lambda p: evaluate(s, p), x0, dt=0.04)
        both_in = np.all(s.domain.contains(xf.reshape(-1, 3)).reshape(xf.shape[:2]), axis=0)
        both_in &= np.all(s.domain.contains(xg.reshape(-1, 3), atol=1e-9).reshape(xg.shape[:2]), axis=0)
        assert both_in.sum() >= 20
        err = np.linalg.norm(xf - xg, axis=2)[:, both_in]  # (time, trajectory)
        np.testing.assert_allclose(b["simulation"]["t"], t)
        for name in ("gronwall", "gain", "contraction"):
            vals = np.array([np.inf if v is None else v for v in curves[name]["values"]])
            assert np.all(err <= vals[:, None]), name


def test_noise_origin_is_recorded_and_read_back(tmp_path):
    from lipfit.data.dataset import read_dataset, write_dataset
    x = np.random.default_rng(0).random((20, 2))
    box = Box.from_arrays([0, 0], [1, 1])
    for ds, source in ((make_dataset(x, x[:, :1], box), "defaulted"), (make_dataset(x, x[:, :1], box, noise_bound=0.1), "given"),
                       (sample(plan_sample(None, "linear", False, None, 20, "uniform", 0.01, 0)), "sampled")):
        assert ds.noise_source == source
        path = tmp_path / f"{source}.h5"
        write_dataset(str(path), ds, {"command": "test"})
        back, _ = read_dataset(str(path))
        assert back.noise_source == source and back.noise_assumed == (source == "defaulted")
        with edit_h5(path) as f:  # a file from before the origin was recorded
            del f.attrs["noise_source"]
        old, _ = read_dataset(str(path))
        assert old.noise_source == ("sampled" if source == "sampled" else "unrecorded")
    assert make_dataset(x, x[:, :1], box).noise_assumed


def test_importing_without_noise_is_labelled_assuming_noise_zero(cli, tmp_path):
    import json

    csv = tmp_path / "m.csv"
    rng = np.random.default_rng(0)
    x = rng.random((40, 2))
    csv.write_text("a,b,y\n" + "\n".join(f"{p},{q},{np.sin(p) + q}" for p, q in x) + "\n")
    for extra, certified in (([], False), (["--noise", "0"], True)):
        data, model = tmp_path / "d.h5", tmp_path / "m.h5"
        assert cli("sample", "--from", str(csv), "--outputs", "y", *extra, "-o", str(data)).exit_code == 0
        assert cli("fit", str(data), "--method", "midpoint", "-o", str(model)).exit_code == 0
        r = cli("bound", str(model), "--lg", "2", "--json")
        assert r.exit_code == 0, r.stderr
        b = json.loads(r.stdout)
        assert b["certified"] == certified
        assert ("assuming noise 0" in (b.get("reason") or "")) == (not certified)


def _tamper(path, key, fn):
    with edit_h5(path) as f:
        group = f["parameters"]
        data = fn(np.asarray(group[key]))
        del group[key]
        group.create_dataset(key, data=data)


@pytest.mark.parametrize("method", ["midpoint", "kirszbraun"])
def test_extension_certificate_is_rederived_and_inconsistent_files_refused(cli, paper_data, tmp_path, method):
    from lipfit.data.dataset import read_dataset
    from lipfit.fitting.backend import load_predictor
    from lipfit.fitting.record import read_model, write_model

    ds, _ = read_dataset(str(paper_data))
    path = tmp_path / "m.h5"
    write_model(str(path), fit(ds, method), {})
    with edit_h5(path) as f:  # a certificate attribute written by hand is not believed
        cert = f["certificate"] if "certificate" in f else f
        for k in list(cert.attrs):
            if "upper" in k:
                cert.attrs[k] = 1e-3
    rec, _ = read_model(str(path))
    assert load_predictor(rec).certified_lipschitz >= ds.lipschitz_data
    _tamper(path, "constants", lambda c: c / 2)  # constants below the data's own L_data
    r = cli("certify", str(path))
    assert r.exit_code == 1 and "inconsistent" in r.stderr and "Traceback" not in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1


def test_kirszbraun_certificate_names_its_theorem_and_tolerance(paper_data):
    from lipfit.data.dataset import read_dataset
    ds, _ = read_dataset(str(paper_data))
    how = fit(ds, "kirszbraun").certificate.method
    assert "Azagra" in how and "tolerance 1e-12" in how

