"""An interrupted fit resumed with --resume ends exactly where the uninterrupted fit ends.

The interruption is simulated at the polling point (``check_interrupt``), at steps inside each
phase: P1/P2 warm start, augmented-Lagrangian inner steps, polish; P3/MLP main phase and polish.
The checkpoint goes through a real model file.  (Real signals: tests/plugins/lipnet/test_signals.py.)
"""

import numpy as np
import pytest

pytest.importorskip("torch")

from lipfit.data.dataset import read_dataset  # noqa: E402
from lipfit.fitting.record import read_model, write_model  # noqa: E402
from lipfit.fitting.stage import fit  # noqa: E402

SMALL = {"width": 12, "depth": 2, "seed": 3}
CASES = {
    "p1": ({"warm_steps": 12, "outer": 3, "inner": 4, "polish": 5}, (5, 14, 19, 27)),
    "p2": ({"warm_steps": 12, "outer": 3, "inner": 4, "polish": 5, "rho": 0.05, "eps": 0.01}, (7, 17, 26)),
    "p3": ({"inner": 30, "polish": 5}, (4, 30, 33)),
    "mse": ({"inner": 30, "polish": 5}, (4, 30, 33)),
    # SOAP (heavyball) in the warm start and the polish: its state goes through the file too
    "p2-soap": ({"warm_steps": 12, "outer": 2, "inner": 3, "polish": 8, "rho": 0.05, "lr": 1e-3,
                 "warm_optimizer": "soap", "polish_method": "soap"}, (6, 14, 20)),
}


def _stop_at(monkeypatch, k: int) -> None:
    import lipfit_lipnet.training as training

    calls = {"n": 0}

    def check():
        calls["n"] += 1
        if calls["n"] == k:
            raise KeyboardInterrupt

    monkeypatch.setattr(training, "check_interrupt", check)


def _weights(rec) -> dict[str, np.ndarray]:
    return {k: np.asarray(v) for k, v in rec.parameters.items() if not k.startswith("_trainer.")}


# make test: P1 (warm start, augmented-Lagrangian steps, polish) and P3 (main phase, polish);
# the slow tier adds P2 and the MLP, whose phases are the same
QUICK = ("p1", "p3", "p2-soap")


@pytest.mark.parametrize("method", [m if m in QUICK else pytest.param(m, marks=pytest.mark.slow) for m in sorted(CASES)])
def test_resume_equals_uninterrupted(method, paper_data, tmp_path, monkeypatch):
    ds = read_dataset(str(paper_data))[0]
    opts = {**SMALL, **CASES[method][0]}
    if "soap" in method:
        pytest.importorskip("heavyball")
    method = method.split("-")[0]
    full = fit(ds, method, options=opts)
    assert full.status == "complete"
    for k in CASES[method][1]:
        with monkeypatch.context() as m:
            _stop_at(m, k)
            part = fit(ds, method, options=opts)
        assert part.status == "interrupted", k
        path = tmp_path / f"part{k}.h5"
        write_model(str(path), part, {})
        assert read_model(str(path))[0].config["trainer"]["optimizer"] is not None
        resumed = fit(ds, method, options={**opts, "resume": str(path)})
        assert resumed.status == "complete"
        a, b = _weights(full), _weights(resumed)
        assert a.keys() == b.keys()
        for name in a:  # same iterates: CPU float64 arithmetic is deterministic here
            np.testing.assert_allclose(b[name], a[name], rtol=0, atol=1e-12, err_msg=f"{method} k={k} {name}")
        # the resumed history continues the interrupted one
        assert len(resumed.history.get("mse", resumed.history.get("warm_mse", []))) >= len(
            part.history.get("mse", part.history.get("warm_mse", [])))


def test_a_complete_model_keeps_no_optimizer_state(paper_data):
    ds = read_dataset(str(paper_data))[0]
    rec = fit(ds, "p3", options={**SMALL, "steps": 5, "polish": 0})
    assert rec.config["trainer"]["optimizer"] is None
    assert not any(k.startswith("_trainer.optim.") for k in rec.parameters)


def test_resume_refuses_a_complete_model(paper_data, tmp_path):
    from lipfit.errors import UsageError

    ds = read_dataset(str(paper_data))[0]
    rec = fit(ds, "p3", options={**SMALL, "steps": 3, "polish": 0})
    path = tmp_path / "m.h5"
    write_model(str(path), rec, {})
    with pytest.raises(UsageError, match="complete fit"):
        fit(ds, "p3", options={**SMALL, "resume": str(path)})


def test_resume_refuses_a_foreign_checkpoint(paper_data, tmp_path):
    from lipfit.errors import UsageError

    ds = read_dataset(str(paper_data))[0]
    rec = fit(ds, "mse", options={**SMALL, "steps": 3, "polish": 0})
    path = tmp_path / "m.h5"
    write_model(str(path), rec, {})
    with pytest.raises(UsageError, match="not lipnet/p3"):
        fit(ds, "p3", options={**SMALL, "resume": str(path)})
