"""The data's envelope bar (lipfit.bounds.data_bound) and bars around any model's values
(lipfit.predict.bars, `lipfit bars`): sound against admissible truths, sharp, never above the
site bar b, and refusals that name the problem."""

from __future__ import annotations

from fractions import Fraction

import numpy as np
import pytest

from lipfit.bounds.data_bound import envelope_data_bound, pointwise_bars, pointwise_data_bound
from lipfit.data.dataset import from_arrays


def _envelopes(q, x, y, lg, eps):
    d = np.linalg.norm(q[:, None, :] - x[None], axis=2)
    s = eps + lg * d
    return (y[None, :, :] + s[:, :, None]).min(axis=1), (y[None, :, :] - s[:, :, None]).max(axis=1)


def test_the_envelope_bar_is_attained_by_the_envelopes_themselves():
    """u and l are admissible truths (l_g-Lipschitz, within eps of the data), so no valid bar is
    below max(|F - u|, |F - l|); the envelope bar equals it up to its rounding allowance."""
    rng = np.random.default_rng(0)
    x = rng.uniform(-1, 1, (60, 2))
    y = np.sin(2 * x[:, :1]) + 0.1 * rng.standard_normal((60, 1))
    eps = 0.1
    lg = float(from_arrays(x, y).lipschitz_data)  # so that the data are consistent: l <= u
    q = rng.uniform(-1.2, 1.2, (4000, 2))
    fq = rng.uniform(-2, 2, (4000, 1))
    u, lo = _envelopes(q, x, y, lg, eps)
    bar = envelope_data_bound(q, fq, x, y, lg, eps)
    attained = np.maximum(np.abs(fq - u), np.abs(fq - lo))[:, 0]
    assert np.all(bar >= attained)
    assert np.allclose(bar, attained, rtol=1e-12, atol=1e-12)


def test_the_envelope_bar_never_exceeds_the_site_bar_and_vanishes_where_the_data_pin_the_truth():
    x = np.array([[0.0], [1.0]])
    y = np.array([[0.0], [1.0]])  # slope 1 = l_g: the only admissible truth on [0, 1] is g(x) = x
    q = np.linspace(0, 1, 11)[:, None]
    site = pointwise_data_bound(q, q.copy(), x, y, 1.0, 0.0)
    env = envelope_data_bound(q, q.copy(), x, y, 1.0, 0.0)
    assert np.all(env <= 1e-14) and site[5] == pytest.approx(1.0)  # |0.5 - 0| + 0.5
    rng = np.random.default_rng(1)
    xs, ys = rng.uniform(-1, 1, (80, 3)), rng.standard_normal((80, 1))
    qs, fs = rng.uniform(-1, 1, (2000, 3)), rng.standard_normal((2000, 1))
    lg = float(from_arrays(xs, ys).lipschitz_data)
    site = pointwise_data_bound(qs, fs, xs, ys, lg, 0.0)
    env = envelope_data_bound(qs, fs, xs, ys, lg, 0.0)
    assert np.all(env <= site * (1 + 1e-12))  # one output: max of minima <= min of maxima
    assert np.max(site / env) > 1.5 and np.mean(env < site * (1 - 1e-9)) > 0.1


@pytest.mark.parametrize("n_out", [1, 3])
def test_bars_around_any_values_hold_for_random_admissible_truths(n_out):
    """Truths g(x) = A x + c sin(a.x) with a known constant; data within eps; the bars around
    arbitrary values hold at dense points, for the data's own truth and for the envelopes."""
    rng = np.random.default_rng(2 + n_out)
    dim = 3
    a_mat = rng.standard_normal((n_out, dim))
    a_vec = rng.standard_normal(dim)
    lg = float(np.linalg.norm(a_mat, 2) + 0.7 * np.linalg.norm(a_vec))

    def truth(z):
        return z @ a_mat.T + 0.7 * np.sin(z @ a_vec)[:, None]

    x = rng.uniform(-1, 1, (300, dim))
    eps = 0.05
    y = truth(x) + rng.uniform(-eps, eps, (300, 1)) / np.sqrt(n_out)
    q = rng.uniform(-1, 1, (20000, dim))
    for values in (truth(q) + rng.normal(scale=0.3, size=(20000, n_out)), np.zeros((20000, n_out))):
        bar = pointwise_bars(q, values, x, y, lg, eps)
        err = np.linalg.norm(values - truth(q), axis=1)
        assert np.all(err <= bar)
        assert np.all(bar <= pointwise_data_bound(q, values, x, y, lg, eps))


def test_the_envelope_bar_holds_in_float64_at_large_offsets():
    """Outputs near 1e8 with tiny spreads: the bar is checked against the envelopes in exact
    rational arithmetic (1-D, where the distance |x - x_i| is the only rounding-free-ish step)."""
    rng = np.random.default_rng(4)
    x = np.sort(rng.uniform(0, 1, 25))[:, None]
    y = 1e8 + 1e-7 * np.cumsum(rng.uniform(0, 1, 25))[:, None]
    lg, eps = 1e-7, 3e-9
    q = rng.uniform(0, 1, (40, 1))
    fq = 1e8 + rng.uniform(0, 3e-6, (40, 1))
    bar = envelope_data_bound(q, fq, x, y, lg, eps)
    for r in range(q.shape[0]):
        terms = [(Fraction(y[i, 0]), Fraction(eps) + Fraction(lg) * abs(Fraction(q[r, 0]) - Fraction(x[i, 0])))
                 for i in range(x.shape[0])]
        u = min(t + s for t, s in terms)
        lo = max(t - s for t, s in terms)
        f = Fraction(fq[r, 0])
        assert Fraction(bar[r]) >= max(u - f, f - lo)


def test_the_kd_tree_path_uses_nearest_envelopes_and_stays_sound(monkeypatch):
    from lipfit.bounds import data_bound

    rng = np.random.default_rng(5)
    x = rng.uniform(-1, 1, (3000, 2))
    y = np.sin(3 * x[:, :1])
    lg = 3.0 * np.sqrt(1.0)  # |d/dx sin(3 x1)| <= 3
    q = rng.uniform(-1, 1, (500, 2))
    fq = np.sin(3 * q[:, :1]) + 0.05
    tree = envelope_data_bound(q, fq, x, y, lg, 0.0)
    monkeypatch.setattr(data_bound, "TREE_ABOVE", 10**9)
    every = envelope_data_bound(q, fq, x, y, lg, 0.0)
    assert np.all(tree >= every * (1 - 1e-12))  # a subset's envelopes are wider, never narrower
    assert np.all(np.abs(fq - np.sin(3 * q[:, :1]))[:, 0] <= tree)


def test_the_certified_sup_over_d_uses_the_envelope_and_still_holds(tmp_path):
    """`bound` of a deliberately offset model: the certified sup is an upper bound of the dense
    maximum of its true error and of the bars."""
    from lipfit.bounds.data_bound import certified_sup
    from lipfit.domain import Box

    rng = np.random.default_rng(6)
    x = rng.uniform(-1, 1, (200, 2))

    def truth(z):
        return np.sin(2 * z[:, :1]) * np.cos(z[:, 1:])

    y = truth(x)
    lg = 2.0 * np.sqrt(2.0)
    box = Box(np.array([-1.0, -1.0]), np.array([1.0, 1.0]), ("a", "b"))

    def model(z):
        return truth(z) + 0.2  # Lipschitz constant lg as well

    br = certified_sup(model, x, y, box, lg, lg, 0.0, np.full(200, 0.2), tolerance=1e-2)
    dense = rng.uniform(-1, 1, (200_000, 2))
    assert np.abs(model(dense) - truth(dense)).max() <= br.upper
    assert pointwise_bars(dense, model(dense), x, y, lg, 0.0).max() <= br.upper


# --- bars around someone else's values --------------------------------------------------------
def _paper_like(tmp_path):
    rng = np.random.default_rng(7)
    x = rng.uniform(-1, 1, (150, 2))
    y = np.column_stack([np.sin(x[:, 0]) + x[:, 1], np.cos(x[:, 1])])
    ds = from_arrays(x, y, {"bounds": {"a": [-1, 1], "b": [-1, 1]}}, 0.0, output_names=("u", "v"))
    path = tmp_path / "data.h5"
    ds.save(str(path))
    lg = float(np.sqrt(1 + 1) + 1)  # ||Dg|| <= ||[[cos, 1], [0, -sin]]|| <= sqrt(2) + 1

    def truth(z):
        return np.column_stack([np.sin(z[:, 0]) + z[:, 1], np.cos(z[:, 1])])

    return ds, path, lg, truth


def test_certified_bars_around_an_sklearn_model_hold_at_dense_points(tmp_path):
    from sklearn.neighbors import KNeighborsRegressor

    from lipfit.predict.bars import certified_bars

    ds, path, lg, truth = _paper_like(tmp_path)
    knn = KNeighborsRegressor(5).fit(ds.x, ds.y)
    q = np.random.default_rng(8).uniform(-1, 1, (20000, 2))
    res = certified_bars(path, q, model=knn, lg=lg)
    assert res.certified and res.certified_rows.all()
    assert np.all(np.linalg.norm(res.y - truth(q), axis=1) <= res.bound)
    same = certified_bars(ds, q, values=knn.predict(q), lg=lg)
    assert np.array_equal(same.bound, res.bound)


def test_certified_bars_refuse_what_they_cannot_use(tmp_path):
    from lipfit.errors import LipfitError, UsageError
    from lipfit.predict.bars import certified_bars

    ds, _, lg, _ = _paper_like(tmp_path)
    q = np.zeros((4, 2))
    with pytest.raises(UsageError, match="exactly one"):
        certified_bars(ds, q, lg=lg)
    with pytest.raises(LipfitError, match=r"shape \(4, 1\).*\(4, 2\)"):
        certified_bars(ds, q, values=np.zeros((4, 1)), lg=lg)
    with pytest.raises(LipfitError, match="non-finite values at 1 of 4"):
        certified_bars(ds, q, values=np.array([[0, 0], [np.nan, 0], [0, 0], [0, 0]]), lg=lg)


def test_the_bars_command_matches_predict_and_reads_onnx_and_csv_columns(tmp_path, cli):
    import csv

    ds, path, lg, truth = _paper_like(tmp_path)
    model = tmp_path / "m.h5"
    assert cli("fit", str(path), "--method", "midpoint", "-o", str(model)).exit_code == 0
    assert cli("export", str(model), "-o", str(tmp_path / "m.onnx")).exit_code == 0
    q = np.random.default_rng(9).uniform(-1, 1, (300, 2))
    np.savetxt(tmp_path / "q.csv", q, delimiter=",", header="a,b", comments="")
    lgs = f"{lg!r}"
    r = cli("predict", str(model), str(tmp_path / "q.csv"), "--with-bound", "--lg", lgs, "-o", str(tmp_path / "p.csv"))
    assert r.exit_code == 0, r.output
    # the columns of predict's CSV, reordered and with an extra one: picked by name
    with open(tmp_path / "p.csv") as fh:
        rows = list(csv.DictReader(fh))
    with open(tmp_path / "given.csv", "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["note", "v", "u", "b", "a"])
        w.writerows([["x", r_["v"], r_["u"], r_["b"], r_["a"]] for r_ in rows])
    r = cli("bars", str(path), "--predictions", str(tmp_path / "given.csv"), "--lg", lgs, "-o", str(tmp_path / "b1.csv"))
    assert r.exit_code == 0, r.output
    r = cli("bars", str(path), "--model", str(tmp_path / "m.onnx"), "--points", str(tmp_path / "q.csv"), "--lg", lgs,
            "-o", str(tmp_path / "b2.npy"))
    assert r.exit_code == 0, r.output
    assert "300 of 300 certified" in r.output
    p = np.loadtxt(tmp_path / "p.csv", delimiter=",", skiprows=1)
    b1 = np.loadtxt(tmp_path / "b1.csv", delimiter=",", skiprows=1)
    b2 = np.load(tmp_path / "b2.bound.npy")
    assert np.array_equal(b1[:, :4], p[:, :4])
    # the lipfit model's own envelope band may be tighter than bars from its values alone
    assert np.all(p[:, 4] <= b1[:, 4]) and np.allclose(b2, b1[:, 4], rtol=1e-12)
    assert np.all(np.linalg.norm(b1[:, 2:4] - truth(q), axis=1) <= b1[:, 4])


@pytest.mark.parametrize("args, code, message", [
    ([], 2, "exactly one"),
    (["--model", "m.onnx"], 2, "--model needs --points"),
    (["--predictions", "q.csv", "--points", "q.csv"], 2, "--points goes with --model"),
    (["--predictions", "q.npy"], 2, "takes a CSV file"),
    (["--predictions", "q.csv"], 1, "3 columns, expected the 2 input(s) then the 2 prediction(s)"),
    (["--model", "m.txt", "--points", "q.csv"], 2, "unknown model format '.txt'"),
    (["--model", "bad.onnx", "--points", "q.csv"], 1, "not a readable ONNX model"),
])
def test_the_bars_command_refuses_bad_input_in_one_line(tmp_path, cli, args, code, message, monkeypatch):
    _, path, _, _ = _paper_like(tmp_path)
    monkeypatch.chdir(tmp_path)
    np.savetxt("q.csv", np.zeros((3, 3)), delimiter=",")
    np.save("q.npy", np.zeros((3, 4)))
    (tmp_path / "bad.onnx").write_bytes(b"not a graph")
    (tmp_path / "m.txt").write_text("x")
    (tmp_path / "m.onnx").write_bytes(b"")
    r = cli("bars", str(path), *args, "--lg", "3", "-o", "out.csv")
    assert r.exit_code == code, r.output
    assert message in r.output and "Traceback" not in r.output
    assert not (tmp_path / "out.csv").exists()


@pytest.mark.parametrize("n_out", [1, 3])
def test_pointwise_bars_shared_distances_give_each_bars_own_bits(n_out):
    """pointwise_bars computes b and the envelope bar from one distance block a chunk; the
    result is the elementwise least of the two computed alone, bit for bit, with per-sample
    noise bounds and in a weighted metric too."""
    from lipfit.metric import Metric

    rng = np.random.default_rng(5)
    x = rng.uniform(-1, 1, (300, 3))
    y = rng.standard_normal((300, n_out))
    q = rng.uniform(-1.2, 1.2, (2500, 3))
    fq = rng.standard_normal((2500, n_out))
    for noise, metric in ((0.05, Metric()), (rng.uniform(0, 0.1, 300), Metric("l2", (1.0, 2.0, 0.5)))):
        alone = np.minimum(pointwise_data_bound(q, fq, x, y, 1.7, noise, metric),
                           envelope_data_bound(q, fq, x, y, 1.7, noise, metric))
        assert np.array_equal(pointwise_bars(q, fq, x, y, 1.7, noise, metric), alone)
    # against the definitions, by numpy in one pass (Euclidean, eps-bar 0.05)
    u, lo = _envelopes(q, x, y, 1.7, 0.05)
    e = np.maximum(np.maximum(u - fq, fq - lo), 0.0)
    env = np.sqrt((e * e).sum(axis=1))
    d = np.linalg.norm(q[:, None, :] - x[None], axis=2)
    b = (np.linalg.norm(fq[:, None, :] - y[None], axis=2) + 1.7 * d + 0.05).min(axis=1)
    bars = pointwise_bars(q, fq, x, y, 1.7, 0.05)
    assert np.all(bars >= np.minimum(b, env))
    np.testing.assert_allclose(bars, np.minimum(b, env), rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("n_out", [1, 2])
def test_a_certified_sup_over_many_data_bounds_cells_through_near_sites_and_holds(monkeypatch, n_out):
    """Above TREE_ABOVE data a cell is bounded through its centre's CELL_SITES nearest sites
    (a subset: valid, only wider): the upper end still bounds the dense maximum of the bars and
    of the true error, and stays near the bracket computed with every site."""
    from lipfit.bounds import data_bound
    from lipfit.bounds.data_bound import certified_sup
    from lipfit.domain import Box

    rng = np.random.default_rng(7)
    x = rng.uniform(-1, 1, (2600, 2))

    def truth(z):
        return np.hstack([np.sin(2 * z[:, :1]) * np.cos(z[:, 1:]), 0.5 * z[:, :1] * z[:, 1:]])[:, :n_out]

    y = truth(x)
    lg = 2.0 * np.sqrt(2.0)
    box = Box(np.array([-1.0, -1.0]), np.array([1.0, 1.0]), ("a", "b"))

    def model(z):
        return truth(z) + 0.05 * np.cos(5 * z[:, :1])

    res = np.linalg.norm(model(x) - y, axis=1)
    near = certified_sup(model, x, y, box, lg, lg, 0.0, res, tolerance=1e-2)
    q = rng.uniform(-1, 1, (20_000, 2))
    fq = model(q)
    bars = (pointwise_bars if n_out == 1 else pointwise_data_bound)(q, fq, x, y, lg, 0.0)
    assert near.upper >= bars.max()
    assert near.upper >= np.linalg.norm(fq - truth(q), axis=1).max()
    monkeypatch.setattr(data_bound, "TREE_ABOVE", 10**9)
    every = certified_sup(model, x, y, box, lg, lg, 0.0, res, tolerance=1e-2)
    assert near.lower <= every.upper and every.lower <= near.upper
    assert near.upper <= 1.05 * every.upper
