"""Every number labelled certified holds: the audit cases of paths that once stated a false
certificate (softplus's switch point, stored envelope targets, stored certificates shown by
``info``, a lower bound on l_g resting on a defaulted noise bound, float evaluation in the
data-driven sup bound, unrounded system constants)."""

from __future__ import annotations

import json

import numpy as np
import pytest

import lipfit

torch = pytest.importorskip("torch")


from tests.helpers import edit_h5


# --- softplus: one formula on both sides of torch's threshold ---------------------------------
def _slope_across(predict, x0: np.ndarray, direction: np.ndarray, ulps: int = 4) -> float:
    """Largest |f(a) - f(b)| / |a - b| over points a few ulps apart straddling x0 along direction."""
    step = np.spacing(np.abs(x0).max()) * ulps
    worst = 0.0
    for k in range(1, 40):
        a, b = x0 - k * step * direction, x0 + k * step * direction
        fa, fb = predict(a[None]), predict(b[None])
        gap = np.linalg.norm(b - a)
        if gap > 0:
            worst = max(worst, float(np.linalg.norm(fa - fb) / gap))
    return worst


def _softplus_mlp(tmp_path):
    """The audit's MLP: 1 input, 2 softplus units, first unit w = 1, b = 1, output picks it."""
    x = np.linspace(0.0, 40.0, 9)[:, None]
    ds = lipfit.from_arrays(x, np.sin(x), noise_bound=0.0)
    model = lipfit.fit(ds, method="mse", activation="softplus", width=2, depth=1, steps=1, seed=0)
    params = model.record.parameters
    weights = sorted(k for k in params if k.endswith("weight"))
    biases = sorted(k for k in params if k.endswith("bias"))
    hidden_w, out_w = weights[0], weights[-1]
    params[hidden_w] = np.array([[1.0], [0.0]])
    params[biases[0]] = np.array([1.0, 0.0])
    params[out_w] = np.array([[1.0, 0.0]])
    params[biases[-1]] = np.zeros(1)
    for key in ("x_shift", "y_shift"):
        for name in params:
            if name.endswith(key):
                params[name] = np.zeros_like(params[name])
    path = tmp_path / "softplus.h5"
    model.save(str(path))
    return lipfit.load(str(path))


def test_softplus_mlp_is_lipschitz_across_torchs_switch_point(tmp_path):
    model = _softplus_mlp(tmp_path)
    cert = model.certified_lipschitz
    assert cert is not None and cert == pytest.approx(1.0, rel=1e-9)
    x0 = np.array([19.0])  # pre-activation x + 1 = 20: torch's F.softplus switches here
    slope = _slope_across(model.predict, x0, np.ones(1))
    assert slope <= cert * 1.01, slope  # the old activation gave about 500
    for fmt, suffix in (("torch", ".pt2"), ("onnx", ".onnx")):
        pytest.importorskip("onnxruntime") if fmt == "onnx" else None
        path = tmp_path / f"m{suffix}"
        model.export(str(path))
        if fmt == "torch":
            mod = torch.export.load(str(path)).module()

            def run(p, mod=mod):
                with torch.no_grad():
                    return mod(torch.as_tensor(p)).numpy()
        else:
            import onnxruntime as ort

            sess = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])

            def run(p, sess=sess):
                return sess.run(["y"], {"x": p})[0]
        assert _slope_across(run, x0, np.ones(1)) <= cert * 1.01, fmt


def test_softplus_lipnet_is_lipschitz_across_torchs_switch_point():
    rng = np.random.default_rng(0)
    x = rng.uniform(-1, 1, (30, 2))
    ds = lipfit.from_arrays(x, np.sin(x[:, :1]) + x[:, 1:], noise_bound=0.0)
    model = lipfit.fit(ds, method="p1", layer="spectral", activation="softplus", width=8, depth=2,
                       steps=5, seed=0)
    net = model.predictor.net
    x0 = np.array([0.3, -0.2])
    first = net.hidden[0]
    with torch.no_grad():  # put unit 0's pre-activation exactly at 20 at x0
        s = torch.exp(0.5 * net.log_eta)
        h = s * (torch.as_tensor(x0[None]) - net.x_shift)
        pre = torch.nn.functional.linear(h, first.weights()[0], first.bias)[0, 0]
        first.bias[0] += 20.0 - pre
        w0 = first.weights()[0][0].numpy()
    direction = w0[: 2] / np.linalg.norm(w0[:2])
    slope = _slope_across(model.predictor.predict, x0, direction)
    assert slope <= model.certified_lipschitz * 1.01, (slope, model.certified_lipschitz)


def test_softplus_activation_has_no_step():
    from lipfit_lipnet.activations import make_activation

    act = make_activation("softplus")
    z = torch.tensor([20.0 - 4 * np.spacing(20.0), 20.0, 20.0 + 4 * np.spacing(20.0)], dtype=torch.float64)
    v = act(z).numpy()
    assert np.all(np.diff(v) >= 0)  # monotone: the old one stepped down by 2.1e-9 at 20
    assert v[1] == pytest.approx(20.0 + np.log1p(np.exp(-20.0)), abs=1e-14)


# --- stored envelope targets are checked against the embedded dataset -------------------------
def _midpoint_file(tmp_path, eps: float = 0.0):
    rng = np.random.default_rng(1)
    x = rng.uniform(-1, 1, (40, 2))
    ds = lipfit.from_arrays(x, np.sin(2 * x[:, :1]) + x[:, 1:], noise_bound=0.0)
    path = tmp_path / "mid.h5"
    lipfit.fit(ds, method="midpoint", eps=eps).save(str(path))
    return path


@pytest.mark.parametrize("eps", [0.0, 0.05])
def test_shifted_envelope_targets_are_refused(tmp_path, cli, eps):
    path = _midpoint_file(tmp_path, eps)
    with edit_h5(path) as f:
        for key in ("upper_targets", "lower_targets"):
            f["parameters"][key][...] = f["parameters"][key][...] + 5.0
    before = path.read_bytes()
    pts = tmp_path / "pts.npy"
    np.save(pts, np.zeros((3, 2)))
    out = tmp_path / "pred.csv"
    res = cli("predict", str(path), str(pts), "--with-bound", "--lg", "3", "-o", str(out))
    assert res.exit_code == 1 and "upper_targets" in res.output and "inconsistent" in res.output
    assert not out.exists() and path.read_bytes() == before


def test_kirszbraun_targets_far_from_y_are_refused(tmp_path):
    rng = np.random.default_rng(2)
    x = rng.uniform(-1, 1, (20, 2))
    ds = lipfit.from_arrays(x, np.stack([x[:, 0], x[:, 1] ** 2], axis=1), noise_bound=0.0)
    path = tmp_path / "k.h5"
    lipfit.fit(ds, method="kirszbraun").save(str(path))
    with edit_h5(path) as f:
        f["parameters"]["targets"][...] = f["parameters"]["targets"][...] + 1.0
    with pytest.raises(lipfit.LipfitError, match="targets"):
        lipfit.load(str(path)).predict(np.zeros((1, 2)))


def test_untouched_envelope_files_still_load(tmp_path):
    for eps in (0.0, 0.05):
        model = lipfit.load(str(_midpoint_file(tmp_path, eps)))
        y, bound, ok = model.predict(np.zeros((2, 2)), return_bound=True, lg=3.0)
        assert np.all(np.isfinite(bound))


# --- info shows the re-derived certificate, not the stored one --------------------------------
def test_info_shows_the_rederived_certificate(tmp_path, cli):
    path = _midpoint_file(tmp_path)
    true_l = lipfit.load(str(path)).certified_lipschitz
    with edit_h5(path) as f:
        f["certificate"].attrs["lipschitz_upper"] = 0.001
    res = cli("info", str(path), "--json")
    assert res.exit_code == 0, res.output
    cert = json.loads(res.output)["model"]["certificate"]
    assert cert["lipschitz_upper"] == true_l and cert["rederived"] is True
    assert cert["stored"] == 0.001 and "not what its parameters prove" in cert["note"]
    table = cli("info", str(path)).output
    assert "re-derived" in table and "1.0e-03" not in table.split("stored certificate")[0]


def test_info_labels_a_certificate_it_cannot_rederive_as_stored(tmp_path, cli):
    path = _midpoint_file(tmp_path)
    with edit_h5(path) as f:
        f.attrs["backend"] = "no_such_backend"
    res = cli("info", str(path), "--json")
    cert = json.loads(res.output)["model"]["certificate"]
    assert cert["lipschitz_upper"] is None and cert["rederived"] is False and "not re-derived" in cert["note"]
    table = cli("info", str(path)).output
    assert "certified Lipschitz" not in table and "unchecked" in table


# --- the data's lower bound on l_g is certified only under a noise bound someone gave --------
def _noise_only_data(noise_given: bool):
    from lipfit.data.dataset import make_dataset
    from lipfit.domain import Box

    rng = np.random.default_rng(3)
    x = rng.random((120, 2))
    y = 0.05 * rng.uniform(-1, 1, (120, 1))  # g = 0: l_g = 0
    return make_dataset(x, y, Box.from_arrays([0, 0], [1, 1]), noise_bound=0.05 if noise_given else None)


#: coarse certified sups (what the test checks is the lower bound on l_g beside them)
LOOSE_SUPS = {"tolerance": 0.1, "data_tolerance": 0.3}


def test_lg_lower_bound_on_a_defaulted_noise_bound_is_not_certified():
    from lipfit.bounds.stage import bound_model
    from lipfit.fitting.stage import fit

    ds = _noise_only_data(noise_given=False)
    assert ds.noise_assumed
    b = bound_model(fit(ds, "midpoint"), lg="estimate", **LOOSE_SUPS)
    assert b["l_g_lower"]["value"] > 0.5  # a slope of pure noise: the true l_g is 0
    assert b["l_g_lower"]["certified"] is False and b["l_g_lower_certified"] is None
    assert "noise" in b["l_g_lower"]["not_certified_because"]
    assert "only if every" in b["l_g_note"]
    ds = _noise_only_data(noise_given=True)
    b = bound_model(fit(ds, "midpoint"), lg="estimate", **LOOSE_SUPS)
    assert b["l_g_lower"]["certified"] is True and b["l_g_lower_certified"] == b["l_g_lower"]["value"] == 0.0


def test_lg_lower_bound_charges_the_rounding_before_the_cancellation():
    from fractions import Fraction

    from lipfit.bounds.lg_estimate import certified_lower_bound

    # ||y_i - y_j|| lands within a few ulps of 2 eps: the exact slope is tiny or zero, and a
    # rounding of dy upwards must not survive the subtraction
    rng = np.random.default_rng(4)
    for _ in range(200):
        x = rng.random((2, 3))
        eps = float(rng.uniform(0.1, 1.0))
        d = rng.normal(size=3)
        y0 = rng.normal(size=3)
        y1 = y0 + d / np.linalg.norm(d) * 2 * eps * (1 + rng.integers(-4, 5) * 2.0**-52)
        y = np.stack([y0, y1])
        got = certified_lower_bound(x, y, eps)
        dy2 = sum((Fraction(a) - Fraction(b)) ** 2 for a, b in zip(y[0], y[1]))
        dx2 = sum((Fraction(a) - Fraction(b)) ** 2 for a, b in zip(x[0], x[1]))
        # got <= (sqrt(dy2) - 2 eps)_+ / sqrt(dx2), checked without roots: got * sqrt(dx2) + 2 eps <= sqrt(dy2)
        lhs = Fraction(got) * Fraction(float(np.sqrt(float(dx2)))) * (1 - Fraction(1, 2**50))
        if got > 0:
            t = lhs + 2 * Fraction(eps)
            assert t * t <= dy2, (got, eps)


# --- constants of the registered systems are proven upper bounds ------------------------------
def test_registered_constants_are_upper_bounds_of_the_exact_ones():
    from fractions import Fraction

    from lipfit.systems.library import BUILTIN_SYSTEMS

    # linear: ||A||_2^2 is the largest root of t^2 - 6.25 t + 4, exactly
    lin = BUILTIN_SYSTEMS["linear"]
    c = Fraction(lin.lipschitz(lin.domain))
    t = c * c
    assert t * t - Fraction(25, 4) * t + 4 > 0 and t > Fraction(25, 8)  # above the largest root
    assert float(c) >= 2.35078105935821220  # the unrounded LAPACK value 2.3507810593582112 is below it
    # the paper's field: sigma_max at the vertex (-2, 2) equals the exact value up to rounding
    paper = BUILTIN_SYSTEMS["paper"]
    j = np.array([[-1.0, 0, 1], [-4, -1, 3], [-1, 0, -1]])
    exact = np.sqrt(max(np.linalg.eigvalsh(j.T @ j)))
    assert paper.lipschitz(paper.domain) >= exact * (1 + 1e-15) and paper.lipschitz(paper.domain) <= exact * (1 + 1e-12)


# --- exports say what their certificate is about ----------------------------------------------
def test_export_metadata_states_the_certificates_scope(tmp_path):
    from lipfit.export.stage import read_metadata

    model = lipfit.load(str(_midpoint_file(tmp_path)))
    model.export(str(tmp_path / "m.pt2"))
    meta = read_metadata(str(tmp_path / "m.pt2"))
    assert "exact arithmetic" in meta["certificate_scope"] and "float32" in meta["certificate_scope"]


# --- the sup bounds charge the float evaluation error of the delivered values -----------------
def test_sup_bounds_hold_for_the_delivered_values_near_1e15():
    from fractions import Fraction

    from lipfit.bounds.stage import bound_model

    x = np.array([[0.0], [1.0]])
    ds = lipfit.from_arrays(x, np.full((2, 1), 1e15), noise_bound=0.0)
    model = lipfit.fit(ds, method="mcshane", lipschitz=0.876)
    b = bound_model(model.record, lg=1e-9)  # g: any 1e-9-Lipschitz function through the data
    assert b["certified"] and b["evaluation_error"] > 0
    q = np.linspace(0.0, 1.0, 4001)[:, None]
    delivered = model.predict(q)[:, 0]
    # g = 1e15 is 1e-9-Lipschitz and fits the data: the delivered error against it, exactly
    observed = max(abs(Fraction(float(v)) - 10**15) for v in delivered)
    assert observed == 0.5  # the float rounding of 1e15 + 0.438 at the middle
    for key in ("sup_error_bound", "sup_error_bound_tight", "sup_error_bound_best"):
        assert b[key] >= observed, key
    assert b["sup_error_bound_data"]["upper"] >= observed  # it was 0.378 before the charge


def _reference(graph, x):
    """The graph in 80-bit extended precision: a reference 11 bits finer than float64."""
    ld = np.longdouble
    h = x.astype(ld)
    act = {"relu": lambda z: np.maximum(z, 0), "tanh": np.tanh,
           "softplus": lambda z: np.maximum(z, 0) + np.log1p(np.exp(-np.abs(z)))}
    for op in graph.ops:
        a = {k: np.asarray(v).astype(ld) for k, v in op.arrays.items()}
        if op.kind == "affine":
            h = h @ a["weight"].T + a["bias"]
        elif op.kind == "activation":
            h = act[op["name"]](h)
        elif op.kind == "sandwich":
            h = act[op["activation"]](h @ a["weight_in"].T + a["bias"]) @ a["weight_out"].T
        elif op.kind == "sll":
            h = h - 2 * (act[op["activation"]](h @ a["weight"].T + a["bias"]) * a["t"]) @ a["weight"]
        else:
            raise AssertionError(op.kind)
    return h


@pytest.mark.parametrize("method, options", [
    ("p1", {"layer": "sandwich"}), ("p1", {"layer": "orthogonal"}), ("p1", {"layer": "sll"}),
    ("p1", {"layer": "aol", "activation": "softplus"}), ("mse", {"activation": "tanh"})])
def test_evaluation_error_bounds_the_float_error_of_predict(method, options):
    from lipfit.fitting.backend import evaluation_error

    rng = np.random.default_rng(7)
    x = rng.uniform(-3, 3, (50, 2))
    y = np.stack([np.sin(x[:, 0]) * x[:, 1], x[:, 0] - x[:, 1] ** 2], axis=1) * 1e6 + 3e11  # large outputs
    ds = lipfit.from_arrays(x, y, noise_bound=0.0)
    model = lipfit.fit(ds, method=method, width=16, depth=2, steps=10, seed=2, **options)
    pred = model.predictor
    bound = evaluation_error(pred, ds.box.lo, ds.box.hi)
    q = ds.box.lo + rng.random((3000, 2)) * ds.box.widths
    err = np.linalg.norm((pred.predict(q).astype(np.longdouble) - _reference(pred.export_graph(), q)), axis=1)
    assert float(err.max()) > 0 and float(err.max()) <= bound, (float(err.max()), bound)


def test_kirszbraun_value_error_bound_covers_perturbed_weights():
    from lipfit_extension.kirszbraun import Kirszbraun

    rng = np.random.default_rng(8)
    x = rng.uniform(-2, 2, (30, 3))
    y = np.stack([x[:, 0] * x[:, 1], np.sin(x[:, 2])], axis=1)
    from lipfit.data.lipdata import lipschitz_data_reference

    k = Kirszbraun(x, y, lipschitz_data_reference(x, y).value * 1.1)
    for q in rng.uniform(-2.5, 2.5, (20, 3)):
        support, lam = k.weights(q)
        anchor = k.y[support[0]]
        value = anchor + lam @ (k.y[support] - anchor)
        base = k.errors.error(q, support, lam, anchor)
        assert base <= k.budget(float(np.linalg.norm(q)))
        for scale in (1e-6, 1e-3, 1e-1):  # worse weights: their bound must cover how far they moved
            bad = np.abs(lam + scale * rng.normal(size=lam.size))
            bad /= bad.sum()
            moved = anchor + bad @ (k.y[support] - anchor)
            assert k.errors.error(q, support, bad, anchor) >= np.linalg.norm(moved - value) - base


def test_kirszbraun_sup_bounds_charge_their_evaluation_budget():
    from lipfit.bounds.stage import bound_model

    rng = np.random.default_rng(8)
    x = rng.uniform(-1, 1, (25, 2))
    ds = lipfit.from_arrays(x, np.stack([x[:, 0], np.sin(x[:, 1])], axis=1), noise_bound=0.0)
    b = bound_model(lipfit.fit(ds, method="kirszbraun").record, lg=2.0)
    assert b["certified"] and 0 < b["evaluation_error"] < 1e-3


# --- certified searches stop on a work count, not the clock ------------------------------------
def test_covering_and_tight_bound_do_not_depend_on_the_clock(monkeypatch):
    import time as time_module

    from lipfit.bounds.covering import covering_radius, weighted_covering
    from lipfit.domain import Box

    rng = np.random.default_rng(5)
    x = rng.random((200, 3))
    r = rng.uniform(0, 0.01, 200)
    box = Box.from_arrays([0, 0, 0], [1, 1, 1])
    calm = covering_radius(x, box, 1e-4), weighted_covering(x, box, 2.0, r, 1e-4)
    clock = iter(range(0, 10**9, 1000))  # a machine so loaded that every reading is 1,000 s later
    monkeypatch.setattr(time_module, "perf_counter", lambda: float(next(clock)))
    loaded = covering_radius(x, box, 1e-4), weighted_covering(x, box, 2.0, r, 1e-4)
    for a, b in zip(calm, loaded):
        assert (a.lower, a.upper, a.cells) == (b.lower, b.upper, b.cells)


def test_figures_are_written_atomically(tmp_path, monkeypatch):
    """A figure whose drawing fails leaves the previous file as it was and no temporary file."""
    pytest.importorskip("matplotlib")
    from lipfit.render import plots
    path = tmp_path / "f.png"
    t = np.linspace(0, 1, 5)
    plots.error_over_time([("a", t, t + 1)], path, "first")
    before = path.read_bytes()
    import matplotlib.figure

    def broken(self, fname, *a, **k):  # writes part of the file, then fails
        with open(fname, "wb") as fh:
            fh.write(b"\x89PNG partial")
        raise OSError("disk full")

    monkeypatch.setattr(matplotlib.figure.Figure, "savefig", broken)
    with pytest.raises(OSError):
        plots.error_over_time([("a", t, t + 2)], path, "second")
    assert path.read_bytes() == before and sorted(p.name for p in tmp_path.iterdir()) == ["f.png"]
