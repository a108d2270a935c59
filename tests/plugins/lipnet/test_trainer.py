"""The LipNet/MLP trainer's budgets and bookkeeping: --steps bounds the whole fit, --time-limit
stops it with a complete certified model, P2 holds eta at its cap, the spectral layer's power
iteration keeps the certificate exact, the history summary names every phase, and the
data-dependent biases put each kink at a training point without touching the certificate."""

import time

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from lipfit.data.dataset import make_dataset  # noqa: E402
from lipfit.domain import Box  # noqa: E402
from lipfit.errors import LipfitError, UsageError  # noqa: E402
from lipfit.fitting.backend import load_predictor  # noqa: E402
from lipfit.fitting.stage import fit  # noqa: E402
from lipfit.render.describe import history_summary  # noqa: E402
from lipfit_lipnet.layers import LAYERS  # noqa: E402
from lipfit_lipnet.training import Settings  # noqa: E402

from tests.helpers import ROOT, random_data  # noqa: E402

TINY = {"width": 16, "depth": 2, "seed": 0}


def _data(n=40):
    rng = np.random.default_rng(0)
    x, y = random_data(rng, n, 2, 2)
    return make_dataset(x, y, Box.from_arrays(x.min(0), x.max(0)))


@pytest.mark.parametrize("steps", [1, 2, 7, 200, 2449, 2450, 10_000])
@pytest.mark.parametrize("al", [True, False])
def test_share_steps_never_exceeds_the_budget(steps, al):
    s = Settings() if al else Settings(outer=1, inner=6000, optimizer="adam")
    default_total = s.total_steps(al)
    s.share_steps(steps, al)
    total = s.total_steps(al)
    assert 1 <= s.outer * s.inner
    assert total <= max(steps, 1)
    if steps >= default_total:  # a budget above the defaults changes nothing
        assert total == default_total


def test_share_steps_keeps_explicit_budgets():
    s = Settings(outer=1, inner=6000, optimizer="adam", polish=100)
    s.share_steps(300, al=False, fixed=frozenset({"polish"}))
    assert (s.polish, s.outer * s.inner) == (100, 200)
    s = Settings(warm_steps=50, polish=10)
    s.share_steps(100, al=True, fixed=frozenset({"warm_steps", "polish"}))
    assert (s.warm_steps, s.polish) == (50, 10) and s.total_steps(al=True) <= 100
    with pytest.raises(UsageError, match="--steps 20 is less than"):
        Settings(polish=30).share_steps(20, al=False, fixed=frozenset({"polish"}))


@pytest.mark.parametrize("method,extra", [("p1", {}), ("p2", {"rho": 0.1}), ("p3", {"rho": 0.1}), ("mse", {})])
def test_steps_bound_every_optimiser_step_of_the_fit(method, extra):
    rec = fit(_data(), method, options={**TINY, **extra, "steps": 40})
    trainer = rec.config["trainer"]
    assert rec.status == "complete"
    assert 0 < trainer["step"] <= 40
    in_phases = sum(trainer["phase_steps"].values())  # the AL's own steps are counted apart
    assert in_phases == trainer["step"] if method in ("p3", "mse") else in_phases < trainer["step"]


def test_time_limit_stops_with_a_complete_certified_model():
    ds = _data()
    t = time.perf_counter()
    rec = fit(ds, "p2", options={**TINY, "rho": 0.1, "time_limit": 0.5})
    assert time.perf_counter() - t < 30  # the default budget would take minutes
    assert rec.status == "time-limited"
    pred = load_predictor(rec)
    assert rec.certificate.upper == pytest.approx(pred.certified_lipschitz, rel=1e-12)
    assert rec.certificate.upper <= 1.1 * ds.lipschitz_data
    j = pred.jacobian(np.random.default_rng(1).uniform(-3, 3, (2000, 2)))
    assert np.linalg.norm(j, ord=2, axis=(1, 2)).max() <= pred.certified_lipschitz
    # a time-limited fit continues from its own iterates
    steps = rec.config["trainer"]["step"]
    import tempfile

    from lipfit.fitting.record import write_model

    with tempfile.TemporaryDirectory() as tmp:
        path = f"{tmp}/m.h5"
        write_model(path, rec, {})
        more = fit(ds, "p2", options={**TINY, "rho": 0.1, "time_limit": 0.5, "resume": path})
    assert more.config["trainer"]["step"] > steps


@pytest.mark.parametrize("bad", [0, -1, "soon", float("nan"), True])
def test_bad_time_limit_is_refused(bad):
    with pytest.raises(UsageError, match="--time-limit"):
        fit(_data(), "p3", options={**TINY, "time_limit": bad})


def test_extensions_refuse_a_time_limit():
    with pytest.raises(UsageError, match="time-limit"):
        fit(_data(), "kirszbraun", options={"time_limit": 5})


@pytest.mark.parametrize("rho", [0.0, 0.1])
def test_p2_holds_eta_at_its_cap(rho):
    ds = _data()
    rec = fit(ds, "p2", options={**TINY, "rho": rho, "steps": 60})
    assert rec.config["net"]["learn_eta"] is False
    cap = (1 + rho) * ds.lipschitz_data
    assert rec.config["eta"] == pytest.approx(cap, rel=1e-6)  # less at most the verification slack
    assert rec.certificate.upper <= cap
    assert all(e == pytest.approx(cap, rel=1e-6) for e in rec.history["eta"])  # it never moved


def test_spectral_power_iteration_keeps_the_certificate_exact():
    torch.manual_seed(0)
    layer = LAYERS["spectral"](6, 9, "relu").double()
    opt = torch.optim.Adam(layer.parameters(), 0.05)
    x = torch.randn(50, 6, dtype=torch.float64)
    for _ in range(30):  # the weights move fast: the carried estimate lags behind
        opt.zero_grad()
        (layer(x) ** 2).sum().backward()
        opt.step()
    layer.eval()
    with torch.no_grad():
        (w,) = layer.weights()
    exact = float(torch.linalg.matrix_norm(w, ord=2))
    # the certificate is the exact norm of the weight actually used (an estimate is never trusted)
    assert layer.certified_factor() == pytest.approx(exact, rel=1e-11)
    assert layer.certified_factor() >= exact
    # the trained function is the one evaluated afterwards: the divisor is stored, not recomputed
    assert torch.equal(w, layer.w.detach() / layer.scale)
    layer.exact_scale()
    assert layer.certified_factor() == pytest.approx(1.0, abs=1e-11)


def test_spectral_lbfgs_polish_optimises_one_fixed_function():
    """L-BFGS's line search compares losses of one function; a power-iteration estimate moving
    between its evaluations made a spectral polish end far above where it began (train MSE
    4.6e-2 -> 1.4e-1 on the paper's data).  On exact norms the polish only descends, and the
    network kept divides by the exact norms of its final weights."""
    from lipfit_lipnet.layers import SpectralLayer

    ds = _data()
    start = fit(ds, "p3", options={**TINY, "layer": "spectral", "inner": 40, "polish": 0})
    polished = fit(ds, "p3", options={**TINY, "layer": "spectral", "inner": 40, "polish": 15, "tol": 1e-12})
    mse = lambda rec: float(((load_predictor(rec).predict(ds.x) - ds.y) ** 2).sum(axis=1).mean())  # noqa: E731
    assert polished.history["polish_mse"][0] <= mse(start) * (1 + 1e-9)  # the polish starts where Adam ended
    assert mse(polished) < 0.8 * mse(start)
    assert all(b <= a * (1 + 1e-12) for a, b in zip(polished.history["polish_mse"], polished.history["polish_mse"][1:]))
    net = load_predictor(polished).net
    for layer in (m for m in net.modules() if isinstance(m, SpectralLayer)):
        assert layer.certified_factor() == pytest.approx(1.0, abs=1e-10)


def test_spectral_files_without_a_stored_divisor_keep_their_function():
    torch.manual_seed(1)
    layer = LAYERS["spectral"](5, 7, "relu", last=True).double()
    state = {k: v for k, v in layer.state_dict().items() if k not in ("scale", "u")}
    fresh = LAYERS["spectral"](5, 7, "relu", last=True).double()
    fresh.load_state_dict(state, strict=True)
    with torch.no_grad():
        (w,) = fresh.eval().weights()
    assert float(torch.linalg.matrix_norm(w, ord=2)) == pytest.approx(1.0, abs=1e-12)


def test_history_summary_names_each_phase_in_order():
    rec = fit(_data(), "p1", options={**TINY, "outer": 2, "inner": 3, "warm_steps": 100, "polish": 2})
    phases = history_summary(rec.history)
    assert [p["phase"] for p in phases] == ["warm", "al", "polish"]
    al = phases[1]
    assert al["records"] == 2 and al["eta"] == pytest.approx(rec.history["eta"][-1])
    assert al["max_residual"] == pytest.approx(rec.history["max_residual"][-1])
    assert phases[2]["mse"] == pytest.approx(rec.history["polish_mse"][-1])


@pytest.mark.parametrize("layer", sorted(LAYERS))
def test_data_dependent_biases_put_each_kink_at_a_training_point(layer):
    from lipfit_lipnet.network import LipNet, NetConfig, certify_lipnet

    ds = _data(30)
    torch.manual_seed(0)
    net = LipNet(NetConfig(2, 2, layer, 16, 3, "relu", False), 2.0, np.zeros(2), np.zeros(2)).double().eval()
    before = certify_lipnet(net)[0]
    x = torch.as_tensor(ds.x)
    net.data_dependent_biases(x, torch.Generator().manual_seed(0))
    assert certify_lipnet(net)[0] == before  # biases enter no certificate
    with torch.no_grad():  # every unit of every hidden layer is zero at one of the training inputs
        h = torch.exp(0.5 * net.log_eta) * x
        if net.out is None:
            h = torch.nn.functional.pad(h, (0, net.cfg.width - 2))
        for lay in net.hidden:
            z = lay.preactivation(h) + lay.bias
            assert float(z.abs().min(dim=0).values.max()) < 1e-12
            assert float(lay.bias.abs().max()) > 0
            h = lay(h)


def test_bias_init_is_a_setting_with_named_choices():
    ds = _data()
    def largest_hidden_bias(rec):
        return max(float(np.abs(v).max()) for k, v in rec.parameters.items()
                   if k.startswith("hidden") and k.endswith(".bias"))

    # one Adam step moves a bias by at most about lr = 5e-3
    zero = fit(ds, "p3", options={**TINY, "steps": 1, "polish": 0, "bias_init": "zero"})
    assert largest_hidden_bias(zero) < 0.01
    data = fit(ds, "p3", options={**TINY, "steps": 1, "polish": 0})
    assert data.config["settings"]["bias_init"] == "data"
    assert largest_hidden_bias(data) > 0.1
    with pytest.raises(UsageError, match="valid choices: data, zero"):
        fit(ds, "p3", options={**TINY, "bias_init": "random"})
    with pytest.raises(UsageError):
        fit(ds, "mse", options={"width": 8, "depth": 1, "bias_init": "data"})


def test_float32_training_returns_a_float64_model_with_exact_shifts():
    ds = _data()
    rec = fit(ds, "mse", options={"width": 8, "depth": 2, "seed": 0, "steps": 20, "polish": 0,
                                 "precision": "float32"})
    weights = {k: v for k, v in rec.parameters.items() if k.endswith(".weight")}
    assert weights and all(v.dtype == np.float64 for v in weights.values())
    # trained in float32: every weight is a float32 number; the shifts keep their float64 values
    assert all(np.array_equal(v, v.astype(np.float32).astype(np.float64)) for v in weights.values())
    assert np.array_equal(rec.parameters["y_shift"], ds.y.mean(axis=0))
    f64 = fit(ds, "mse", options={"width": 8, "depth": 2, "seed": 0, "steps": 20, "polish": 0})
    assert not all(np.array_equal(v, v.astype(np.float32).astype(np.float64))
                   for k, v in f64.parameters.items() if k.endswith(".weight"))
    pred = load_predictor(rec).predict(ds.x)
    assert pred.dtype == np.float64 and np.all(np.isfinite(pred))


def test_stop_mse_ends_the_adam_phase_once_reached():
    ds = _data()
    mse0 = float(((ds.y - ds.y.mean(axis=0)) ** 2).sum(axis=1).mean())
    opts = {"width": 8, "depth": 2, "seed": 0, "inner": 500, "polish": 0}
    loose = fit(ds, "mse", options={**opts, "stop_mse": 10 * mse0})  # met by the first step's start
    assert loose.config["trainer"]["phase_steps"]["main"] == 1
    never = fit(ds, "mse", options={**opts, "inner": 30, "stop_mse": 1e-30})
    assert never.config["trainer"]["phase_steps"]["main"] == 30
    reached = fit(ds, "p3", options={**TINY, "inner": 3000, "polish": 0, "stop_mse": 0.05})
    steps = reached.config["trainer"]["phase_steps"]["main"]
    assert steps < 3000 and reached.history["loss"][-1] <= 0.05


@pytest.mark.parametrize("options, message", [
    ({"precision": "float16"}, "valid choices: float64, float32"),
    ({"stop_mse": -1.0}, "stop_mse"),
])
def test_bad_mlp_training_settings_are_refused(options, message):
    with pytest.raises(UsageError, match=message):
        fit(_data(), "mse", options={"width": 8, "depth": 1, **options})


def test_lipnets_do_not_take_a_training_precision():
    with pytest.raises(UsageError):
        fit(_data(), "p3", options={**TINY, "precision": "float32"})


def test_the_paper_mlp_preset_is_a_valid_fit_config():
    from lipfit.fitting.stage import load_fit_config, plan_fit

    path = ROOT / "examples" / "presets" / "mlp-paper.yaml"
    opts = load_fit_config(str(path))
    assert opts["polish"] == 0 and opts["precision"] == "float32" and opts["stop_mse"] == 1e-9
    plan = plan_fit("mse", None, {}, str(path))
    s = Settings.from_options(plan.options, {})
    assert (s.precision, s.polish, s.stop_mse, s.inner) == ("float32", 0, 1e-9, 100_000)


def test_a_diverged_fit_is_refused_with_one_line():
    with pytest.raises(LipfitError, match="training diverged") as info:
        fit(_data(), "p3", options={**TINY, "steps": 5, "lr": 1e300})
    assert "\n" not in str(info.value)


@pytest.mark.parametrize("layer, mu0", [("sandwich", 1000.0), ("orthogonal", 1000.0), ("spectral", 100.0),
                                        ("sll", 100.0)])
def test_p1_penalty_default_by_layer(layer, mu0):
    rec = fit(_data(), "p1", options={**TINY, "layer": layer, "steps": 3})
    assert rec.config["settings"]["mu0"] == mu0
    assert fit(_data(), "p1", options={**TINY, "layer": layer, "steps": 3, "mu0": 7.0}).config["settings"]["mu0"] == 7.0


def test_soap_warm_start_and_polish_fit_within_the_cap():
    """SOAP (heavyball) as the warm start's and the polish's optimiser: the fit descends, keeps
    P2's certificate at its cap, and records both phases."""
    pytest.importorskip("heavyball")
    ds = _data()
    rho = 0.1
    rec = fit(ds, "p2", options={**TINY, "rho": rho, "warm_steps": 150, "outer": 1, "inner": 2, "polish": 60,
                                 "lr": 1e-3, "warm_optimizer": "soap", "polish_method": "soap"})
    assert rec.status == "complete"
    h = rec.history
    mse0 = float(((ds.y - ds.y.mean(axis=0)) ** 2).sum(axis=1).mean())  # the untrained network's, about
    assert h["warm_mse"][-1] < 0.1 * mse0, (h["warm_mse"], mse0)
    assert rec.config["trainer"]["phase_steps"] == {"warm": 150, "polish": 60}
    assert [p["phase"] for p in history_summary(h)] == ["warm", "al", "polish"]
    pred = load_predictor(rec)
    assert pred.certified_lipschitz <= (1 + rho) * rec.config["lipschitz_reference"] * (1 + 1e-12)
    r = np.linalg.norm(pred.predict(ds.x) - ds.y, axis=1)
    assert np.isclose(float(np.max(r)), h["polish_max_residual"][-1], rtol=1e-9)


def test_soap_without_heavyball_is_a_one_line_usage_error(monkeypatch):
    import sys

    monkeypatch.setitem(sys.modules, "heavyball", None)  # import heavyball raises ImportError
    with pytest.raises(UsageError, match="needs heavyball.*or choose adam"):
        fit(_data(), "p3", options={**TINY, "optimizer": "soap", "inner": 2, "polish": 0})


@pytest.mark.parametrize("key, value", [("warm_optimizer", "lbfgs"), ("polish_method", "adam")])
def test_bad_optimizer_choices_name_the_valid_ones(key, value):
    with pytest.raises(UsageError, match=f"unknown {key} '{value}'; valid choices"):
        fit(_data(), "p2", options={**TINY, key: value})


def test_an_lbfgs_polish_stops_once_its_line_search_stalls(monkeypatch):
    """torch's L-BFGS leaves the weights and its memory unchanged after a line search that finds
    no decrease, so every later step would repeat it: the polish ends there and records it."""
    calls = {"n": 0}
    real = torch.optim.LBFGS.step

    def step(self, closure):
        calls["n"] += 1
        if calls["n"] <= 3:
            return real(self, closure)
        with torch.enable_grad():
            return closure().detach() * 0 + 1.0  # the same start loss, weights untouched

    monkeypatch.setattr(torch.optim.LBFGS, "step", step)
    rec = fit(_data(), "p3", options={**TINY, "inner": 20, "polish": 50, "tol": 1e-12})
    # steps 1-3 are real; step 4 returns 1.0, step 5 returns 1.0 again: stalled
    assert rec.config["trainer"]["phase_steps"]["polish"] == 5
    assert rec.history["polish_stalled"] == [5.0]
    assert [p["phase"] for p in history_summary(rec.history)] == ["main", "polish"]
