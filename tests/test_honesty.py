"""Every number labelled certified holds: the audit cases of paths that once stated a false
certificate (softplus's switch point, stored envelope targets, stored certificates shown by
``info``, a lower bound on l_g resting on a defaulted noise bound, float evaluation in the
data-driven sup bound, unrounded system constants)."""

from __future__ import annotations

import json

import h5py
import numpy as np
import pytest

import lipfit

torch = pytest.importorskip("torch")

from lipfit.rigor import spectral_norm_upper  # noqa: E402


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
