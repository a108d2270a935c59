"""The experiments of the results page: the paper's reported rows, the rows lipfit fits (every
draw and network seed of the compared ones), how a row's runs are named, and a record's figures.

A row's runs: the unsuffixed record is data seed 0 and network seed 0; NAME_dataK is draw K (network
seed 0), NAME_seedS network seed S (draw 0).  full.sh fits exactly MODELS (a test checks it).
"""

from __future__ import annotations

# The paper's reported rows: (train MSE, train Max, test MSE, test Max, Emp. L, Cert. L)
PAPER_T1 = {
    "mlp": (1.0e-9, 9.8e-4, 2.8e-1, 2.95, 76.1062, None),
    "mlp_relu": (1.0e-9, 9.8e-4, 2.8e-1, 2.95, 76.1062, None),  # the paper does not name its activation
    # the paper-like setup (examples/presets/mlp-paper.yaml), tanh and ReLU, beside the same paper row
    "mlp_paper": (1.0e-9, 9.8e-4, 2.8e-1, 2.95, 76.1062, None),
    "mlp_paper_relu": (1.0e-9, 9.8e-4, 2.8e-1, 2.95, 76.1062, None),
    "p1_sandwich": (1.0e-10, 6.7e-5, 1.2e-3, 0.34, 4.6021, 5.3692),
    "p2_sandwich_0.1": (3.1e-10, 2.0e-4, 1.4e-3, 0.42, 4.5207, 4.7608),
    "p2_sandwich_0.05": (3.4e-10, 3.2e-4, 1.9e-3, 0.46, 4.4233, 4.5446),
    "p2_sandwich_0": (9.3e-9, 2.5e-3, 3.6e-3, 0.54, 4.2966, 4.3282),
    "p3_sandwich_0.1": (4.9e-10, 5.0e-4, 2.2e-3, 0.54, 4.4519, 4.7610),
    "p3_sandwich_0.05": (6.4e-10, 6.8e-4, 2.4e-3, 0.54, 4.4111, 4.5446),
    "p3_sandwich_0": (4.3e-7, 1.4e-2, 3.3e-3, 0.61, 4.3000, 4.3282),
}
PAPER_T2 = {
    "0.001": (9.4e-10, 8.6e-4, 2.1e-1, 2.72, 54.3703), "0.005": (1.2e-8, 3.2e-3, 1.0e-1, 1.69, 24.3221),
    "0.01": (1.5e-8, 3.8e-3, 8.2e-2, 2.13, 17.4451), "0.05": (3.2e-7, 1.0e-2, 2.4e-2, 1.19, 11.1999),
    "0.1": (1.0e-5, 3.5e-2, 1.1e-2, 0.72, 7.5957), "0.5": (6.6e-5, 5.6e-2, 3.9e-3, 0.38, 5.6107),
    "1.0": (2.5e-4, 1.4e-1, 4.2e-3, 0.36, 4.8761), "5.0": (7.6e-1, 4.26, 2.42, 4.33, 11.4525),
}
PAPER_T3 = {
    "p1_sandwich": PAPER_T1["p1_sandwich"], "p1_orthogonal": (3.7e-10, 3.1e-4, 1.3e-3, 0.37, 4.5591, 5.7713),
    "p1_spectral": (4.9e-8, 1.7e-3, 7.2e-4, 0.29, 5.0955, 8.0437),
    "p2_sandwich_0.1": PAPER_T1["p2_sandwich_0.1"], "p2_orthogonal_0.1": (4.8e-8, 5.1e-4, 2.9e-3, 0.47, 4.3528, 4.7610),
    "p2_spectral_0.1": (8.9e-5, 9.0e-2, 2.1e-3, 0.42, 4.3554, 4.7614),
    "p3_sandwich_0.1": PAPER_T1["p3_sandwich_0.1"], "p3_orthogonal_0.1": (9.1e-6, 5.8e-2, 3.1e-3, 0.49, 4.3251, 4.7610),
    "p3_spectral_0.1": (1.0e-4, 1.8e-1, 2.1e-3, 0.41, 4.2927, 4.7610),
}


# Table II's MLP setups, each fitted at the paper's eight decays: row-name prefix -> (the setup's
# name in the claims, the sentence above its table)
T2_SETUPS = {
    "mlp_wd": ("lipfit's MLP setup, tanh", "lipfit's MLP setup with AdamW's decoupled weight decay: 6,000 Adam "
               "steps, no polish (a polish of the plain MSE would undo the decay)."),
    "mlp_paper_wd": ("the paper-like setup, tanh", "The paper-like setup (`examples/presets/mlp-paper.yaml`, tanh, "
                     "100,000 Adam steps with the cosine schedule) with the same decoupled weight decay."),
    "mlp_wd_relu": ("lipfit's MLP setup, ReLU", "lipfit's MLP setup with ReLU (`--activation relu`), otherwise as "
                    "above: 6,000 AdamW steps, no polish."),
    "mlp_paper_wd_relu": ("the paper-like setup, ReLU", "The paper-like setup with ReLU (the preset with "
                          "`--activation relu`), otherwise as above."),
}
T2_ROWS = {prefix: {f"{prefix}_{k}": v + (None,) for k, v in PAPER_T2.items()} for prefix in T2_SETUPS}
T2_ALL = {key: p for rows in T2_ROWS.values() for key, p in rows.items()}  # every Table II row
PAPER_L_DATA = 4.3282  # L_data of the paper's draw
# simulated with their figures (Figs. 2-4); the rest of SIM_ROWS are simulated and tabled
SIMULATED = ("p1_sandwich", "p2_sandwich_0.1", "p3_sandwich_0.1", "mlp", "mlp_relu", "mlp_paper", "mlp_paper_relu")
DRAWS = (2, 3)  # data seeds of the further draws of the paper's recipe (0 is data.h5, 1 the test set)
NET_SEEDS = (1,)  # network seeds beside seed 0 of the compared rows, on draw 0
HEADLINE = ("p1_sandwich", "p2_sandwich_0.1", "p3_sandwich_0.1", "mlp", "mlp_paper", "kirszbraun")
T3_LAYERS = tuple(k for k in PAPER_T3 if k not in PAPER_T1)  # Table III's orthogonal and spectral rows
# every row a comparison rests on is run on each further draw (network seed 0) and, the networks, with
# each further network seed (draw 0): the runs of a row are runs_of(row)
DRAWN = (*HEADLINE, *T3_LAYERS)
DRAW_ROWS = tuple(f"{m}_data{k}" for m in DRAWN for k in DRAWS)
SEEDED = tuple(m for m in DRAWN if m != "kirszbraun")  # the exact extension has no network seed
SEED_ROWS = tuple(f"{m}_seed{s}" for m in SEEDED for s in NET_SEEDS)
# the decays each Table II setup is fitted at on the further runs: lipfit's setups (minutes a fit) at
# all eight, the paper-like ones (10-40 minutes a fit) at the three every Table II claim reads (0.001
# and 1.0 for the cost of the decay; 0.001 and 0.01 against 1.0 for the trend; three decays for the
# validation-set claim). full.sh's $decays and $paper_like_decays
PAPER_LIKE_DECAYS = ("0.001", "0.01", "1.0")
REPLICA_DECAYS = {prefix: PAPER_LIKE_DECAYS if prefix.startswith("mlp_paper") else tuple(PAPER_T2)
                  for prefix in T2_SETUPS}
T2_REPLICATED = {prefix: tuple(f"{prefix}_{wd}" for wd in decays) for prefix, decays in REPLICA_DECAYS.items()}
T2_REPLICAS = {prefix: tuple(f"{k}_{run}" for run in (*(f"data{d}" for d in DRAWS), *(f"seed{s}" for s in NET_SEEDS))
                             for k in rows) for prefix, rows in T2_REPLICATED.items()}  # Table II's further runs
LONG_ROWS = {"p2_sandwich_0_long": "p2_sandwich_0", "p3_sandwich_0_long": "p3_sandwich_0"}  # 3x the main phase
PLOTTED = (*SIMULATED, *T2_ALL)  # simulated with figures kept
# every simulated network: the plotted ones and the further runs of the simulated rows (Figs. 2-4's)
SIM_ROWS = (*PLOTTED, *(k for k in (*DRAW_ROWS, *SEED_ROWS) if k.rsplit("_", 1)[0] in SIMULATED))
# `lipfit bound --check` on these (Corollary 1, Theorem 2's terms, Proposition 1's simulation curves)
BOUNDED = ("p1_sandwich", *(k for k in SEED_ROWS if "sandwich" in k))
MODELS = (*PAPER_T1, "kirszbraun", *T2_ROWS["mlp_wd"], *T2_ROWS["mlp_paper_wd"], *T3_LAYERS, *DRAW_ROWS,
          *SEED_ROWS, *LONG_ROWS, *T2_ROWS["mlp_wd_relu"], *T2_ROWS["mlp_paper_wd_relu"],
          *(k for rows in T2_REPLICAS.values() for k in rows))  # the models full.sh fits


def cell(v, fmt=".1e"):
    """V in FMT, or a dash for a missing figure (a table cell)."""
    return "–" if v is None else format(v, fmt)


def draws_of(base: str) -> list[tuple[int, str]]:
    """(data seed, record name) of BASE on every draw: seed 0 is the unsuffixed row."""
    return [(0, base)] + [(k, f"{base}_data{k}") for k in DRAWS]


def seeds_of(base: str) -> list[tuple[int, str]]:
    """(network seed, record name) of BASE on draw 0: seed 0 is the unsuffixed row."""
    return [(0, base)] + [(s, f"{base}_seed{s}") for s in NET_SEEDS]


def runs_of(base: str) -> list[tuple[int, int, str]]:
    """(data seed, network seed, record name) of BASE over every draw and network seed."""
    return [(k, 0, name) for k, name in draws_of(base)] + [(0, s, name) for s, name in seeds_of(base)[1:]]


def cert_over_data(row: dict) -> float:
    """A certify row's certificate as a ratio to its draw's L_data."""
    return row["lipschitz"]["certified_upper"] / row["lipschitz"]["data"]


def cert_ratio(rec: dict) -> float:
    """A record's certificate as a ratio to its draw's L_data."""
    return cert_over_data(rec["certify"])


def span(values: list[float], fmt: str) -> str:
    """"a–b" (or "a") of VALUES, "–" when there are none."""
    if not values:
        return "–"
    lo, hi = format(min(values), fmt), format(max(values), fmt)
    return lo if lo == hi else f"{lo}–{hi}"


def mse_on_test(recs: dict[str, dict], key: str) -> float | None:
    """KEY's test MSE, None when it has no record or no test set."""
    rec = recs.get(key)
    return None if rec is None or rec["certify"].get("test") is None else rec["certify"]["test"]["mse"]


def emp_ratio(recs: dict[str, dict], key: str) -> float | None:
    """KEY's empirical Lipschitz constant as a ratio to its draw's L_data (None without a record)."""
    rec = recs.get(key)
    if rec is None:
        return None
    lip = rec["certify"]["lipschitz"]
    return lip["empirical_lower"] / lip["data"]


def by_run(recs: dict[str, dict], bases) -> dict[tuple[int, int], dict[str, dict]]:
    """{(data seed, network seed): {base: certify row}} over the recorded runs of BASES (see runs_of)."""
    out: dict[tuple[int, int], dict[str, dict]] = {}
    for base in bases:
        for data, net, name in runs_of(base):
            if name in recs:
                out.setdefault((data, net), {})[base] = recs[name]["certify"]
    return out


def run_label(run: tuple[int, int]) -> str:
    """How the page names a run: its data seed and network seed."""
    return f"data {run[0]}, net {run[1]}"


def recorded_runs(recs: dict[str, dict], base: str) -> list[str]:
    """BASE's records over every draw and network seed (see runs_of)."""
    return [name for _d, _n, name in runs_of(base) if name in recs]


def paired_runs(recs: dict[str, dict], base: str, other: str) -> list[tuple[str, str]]:
    """(BASE's record, OTHER's record) of every run (data seed, network seed) that has both."""
    return [(a, b) for (_d, _n, a), (_e, _m, b) in zip(runs_of(base), runs_of(other)) if a in recs and b in recs]


def train_fig(recs: dict[str, dict], key: str, what: str = "max") -> float:
    """KEY's training-set figure WHAT (max or mse)."""
    return recs[key]["certify"]["train"][what]
