"""The MLP's Levenberg-Marquardt polish: the structured kernel against a brute-force Jacobian,
the step against the dense normal equations, and interpolation that L-BFGS does not reach."""

import numpy as np
import pytest

torch = pytest.importorskip("torch")
from torch.func import functional_call, jacrev  # noqa: E402

from lipfit.data.dataset import make_dataset  # noqa: E402
from lipfit.domain import Box  # noqa: E402
from lipfit.errors import UsageError  # noqa: E402
from lipfit.fitting.stage import fit  # noqa: E402
from lipfit_lipnet.gauss_newton import LevenbergMarquardt  # noqa: E402
from lipfit_lipnet.network import LipNet, MLPNet, NetConfig  # noqa: E402
from lipfit_lipnet.training import Settings, polish_solver  # noqa: E402


def _net(n_in=3, n_out=2, width=7, depth=2, activation="tanh", seed=0):
    torch.manual_seed(seed)
    return MLPNet(NetConfig(n_in, n_out, "dense", width, depth, activation, False),
                  0.3 * np.ones(n_in), -0.2 * np.ones(n_out)).double()


def _dense_jacobian(net, x):
    """(N m) x P, rows ordered o N + i like the kernel, by plain autograd."""
    params = dict(net.named_parameters())
    jac = jacrev(lambda p: functional_call(net, p, (x,)))(params)
    n, m = x.shape[0], net.cfg.n_out
    return torch.cat([jac[k].reshape(n, m, -1) for k in params], -1).permute(1, 0, 2).reshape(n * m, -1)


@pytest.mark.parametrize("activation", ["tanh", "relu", "softplus"])
def test_kernel_equals_the_jacobian_gram_matrix(activation):
    net = _net(activation=activation)
    x = torch.randn(9, 3, dtype=torch.float64)
    f, kern = LevenbergMarquardt(net).kernel(x)
    jac = _dense_jacobian(net, x)
    torch.testing.assert_close(kern, jac @ jac.T, rtol=1e-12, atol=1e-12)
    torch.testing.assert_close(f, net(x).detach())


def test_a_step_solves_the_damped_normal_equations():
    net = _net()
    x, y = torch.randn(11, 3, dtype=torch.float64), torch.randn(11, 2, dtype=torch.float64)
    jac = _dense_jacobian(net, x)
    r = (net(x) - y).detach().T.reshape(-1)
    before = [p.detach().clone() for p in net.parameters()]
    lm = LevenbergMarquardt(net, lam=0.5)
    f0 = lm.objective(x, y)
    f1 = lm.step(x, y)
    assert f1 < f0
    lam = lm.lam * 3  # the damping the kept step used
    expected = -torch.linalg.solve(jac.T @ jac + lam * torch.eye(jac.shape[1], dtype=torch.float64), jac.T @ r)
    delta = torch.cat([(p.detach() - b).reshape(-1) for p, b in zip(net.parameters(), before)])
    torch.testing.assert_close(delta, expected, rtol=1e-8, atol=1e-10)


def test_a_step_never_raises_the_objective_and_restores_a_rejected_one():
    net = _net(width=5, activation="relu", seed=2)
    x, y = torch.randn(40, 3, dtype=torch.float64), 10 * torch.randn(40, 2, dtype=torch.float64)
    lm = LevenbergMarquardt(net, lam=1e-12)  # the first tries overshoot and are rejected
    values = [lm.objective(x, y)]
    for _ in range(8):
        values.append(lm.step(x, y))
        assert values[-1] == pytest.approx(lm.objective(x, y), rel=0, abs=0)
    assert all(b <= a for a, b in zip(values, values[1:])) and values[-1] < values[0]


def _paper_like(n=120, seed=0):
    box = Box(np.full(3, -2.0), np.full(3, 2.0))
    rng = np.random.default_rng(seed)
    x = rng.uniform(-2, 2, (n, 3))
    y = np.stack([np.sin(x[:, 0]) + x[:, 1] * x[:, 2], np.cos(x[:, 1]) - 0.5 * x[:, 0]], axis=1)
    return make_dataset(x, y, box)


def test_the_mlp_polish_interpolates_where_lbfgs_does_not():
    ds = _paper_like()
    opts = {"width": 32, "depth": 2, "seed": 0, "steps": 400, "polish": 100, "tol": 1e-4}  # 300 Adam steps
    lm = fit(ds, "mse", options=opts)
    lbfgs = fit(ds, "mse", options={**opts, "polish_method": "lbfgs"})

    def train_mse(rec):
        from lipfit.fitting.backend import load_predictor

        return float(np.mean(np.sum((load_predictor(rec).predict(ds.x) - ds.y) ** 2, axis=1)))

    assert rec_ok(lm) and train_mse(lm) <= 1e-8
    assert train_mse(lbfgs) > 10 * train_mse(lm)
    assert len(lm.history["polish_mse"]) < 100  # stopped once the worst residual was below tol
    assert lm.history["polish_max_residual"][-1] <= 1e-4 < lm.history["polish_max_residual"][-2]


def rec_ok(rec) -> bool:
    return rec.status == "complete" and rec.config["net"]["activation"] == "tanh"


def test_polish_solver_choice():
    mlp_tanh, mlp_relu = _net(), _net(activation="relu")
    lipnet = LipNet(NetConfig(3, 2, "sandwich", 8, 2, "relu", True), 1.0, np.zeros(3), np.zeros(2)).double()
    auto = Settings()
    assert polish_solver(mlp_tanh, auto, 100) == "lm"
    assert polish_solver(mlp_relu, auto, 100) == "lbfgs"
    assert polish_solver(mlp_tanh, auto, 10**6) == "lbfgs"  # the kernel would not fit in memory
    assert polish_solver(lipnet, auto, 100) == "lbfgs"
    assert polish_solver(mlp_relu, Settings(polish_method="lm"), 100) == "lm"
    with pytest.raises(UsageError, match="mlp backend"):
        polish_solver(lipnet, Settings(polish_method="lm"), 100)


def test_a_lipnet_refuses_the_lm_polish_before_training(monkeypatch):
    import lipfit_lipnet.backend as backend

    def no_training(*args, **kwargs):
        raise AssertionError("training started")

    monkeypatch.setattr(backend, "minimise_mse", no_training)
    with pytest.raises(UsageError, match="mlp backend; valid choices here: auto, lbfgs"):
        fit(_paper_like(30), "p3", options={"width": 8, "depth": 1, "steps": 2, "polish_method": "lm"})


def test_unknown_polish_method_names_the_choices():
    with pytest.raises(UsageError, match="valid choices: auto, lbfgs, lm"):
        fit(_paper_like(30), "mse", options={"width": 8, "depth": 1, "steps": 2, "polish_method": "newton"})


def test_weight_decay_is_decoupled_and_skips_the_polish():
    ds = _paper_like(60)
    opts = {"width": 16, "depth": 2, "seed": 0, "steps": 200}
    plain = fit(ds, "mse", options=opts)
    decayed = fit(ds, "mse", options={**opts, "weight_decay": 0.5})
    assert decayed.config["settings"]["polish"] == 0 and "polish_mse" not in decayed.history
    assert 0 < plain.config["settings"]["polish"] < 200 and "polish_mse" in plain.history  # its share of --steps

    def norm(rec):
        return sum(float(np.sum(np.asarray(v) ** 2)) for k, v in rec.parameters.items()
                   if k.endswith("weight"))

    assert norm(decayed) < norm(plain)
    # decoupled (AdamW): with a zero gradient a step shrinks the weights by lr * wd exactly,
    # where Adam's coupled L2 would normalise wd * theta into a step of lr
    import lipfit_lipnet.training as training

    w = torch.nn.Parameter(torch.ones(4, dtype=torch.float64))
    opt = training.OPTIMIZERS["adam"](None, [w], Settings(lr=1e-2, weight_decay=0.25))
    w.grad = torch.zeros_like(w)
    opt.step()
    torch.testing.assert_close(w.detach(), torch.full((4,), 1 - 1e-2 * 0.25, dtype=torch.float64))
