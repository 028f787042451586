"""Figures of a run and of a sweep (matplotlib, PNG, headless).

Run: plan view (AUV truth, AUV estimate, USV track), absolute errors over time, planner cost
terms over time. Sweep: the equivalents of the paper's Figs. 6-10: mean AE over time per
trajectory for each case, USV MAS and MATR per case and trajectory, RMSE per case and
trajectory, and RMSE and energy (MAS, MATR) against each factor.
"""

from __future__ import annotations

import pathlib

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from foa_analysis import metrics  # noqa: E402

MODE_LABELS = {"optimized": "Optimized", "straight": "Straight", "linear_follow": "LinearFollow",
               "sin_follow_1": "SinFollow 1", "sin_follow_2": "SinFollow 2", "sin_follow_3": "SinFollow 3"}


def _save(fig, path):
    path = pathlib.Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def run_figures(tables, out_dir, title="") -> list:
    """The three figures of one run into out_dir; returns their paths."""
    out_dir = pathlib.Path(out_dir)
    paths = []
    auv, usv, est = tables.auv_truth, tables.usv_truth, tables.estimates
    fig, ax = plt.subplots(figsize=(7, 6))
    if len(auv.t):
        ax.plot(auv.p[:, 0], auv.p[:, 1], "k-", lw=1.5, label="AUV truth")
        ax.plot(auv.p[0, 0], auv.p[0, 1], "ko", ms=5)
    if len(est.t):
        ax.plot(est.p[:, 0], est.p[:, 1], ".", color="tab:red", ms=3, label="AUV estimate")
    if len(usv.t):
        ax.plot(usv.p[:, 0], usv.p[:, 1], "-", color="tab:blue", lw=1, label="USV track")
        ax.plot(usv.p[0, 0], usv.p[0, 1], "o", color="tab:blue", ms=5)
    ax.set_xlabel("east [m]")
    ax.set_ylabel("north [m]")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(alpha=0.3)
    ax.legend(loc="best")
    ax.set_title(f"Plan view {title}".strip())
    paths.append(_save(fig, out_dir / "plan_view.png"))

    t, ae_p, ae_v = metrics.errors_over_time(tables)
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(8, 5.5), sharex=True)
    a1.plot(t, ae_p, color="tab:red")
    a1.set_ylabel("position AE [m]")
    a2.plot(t, ae_v, color="tab:purple")
    a2.set_ylabel("velocity AE [m/s]")
    a2.set_xlabel("time [s]")
    for a in (a1, a2):
        a.grid(alpha=0.3)
    a1.set_title(f"Absolute estimation error {title}".strip())
    paths.append(_save(fig, out_dir / "errors.png"))

    pl = tables.planner
    fig, axes = plt.subplots(4, 1, figsize=(8, 7), sharex=True)
    for a, values, label in zip(axes, (pl.f1, pl.f2, pl.f3, pl.total),
                                ("F1 sum sqrt(CRLB) [m]", "F2 d1 + d2 [m]", "F3 |theta_v| [rad]", "F total")):
        a.plot(pl.t, values, lw=1)
        a.set_ylabel(label, fontsize=8)
        a.grid(alpha=0.3)
        if len(values) and np.nanmax(values) > 100 * max(np.nanmin(np.abs(values)), 1e-9):
            a.set_yscale("log")
    axes[-1].set_xlabel("time [s]")
    axes[0].set_title(f"Planner cost terms over the horizon {title}".strip())
    paths.append(_save(fig, out_dir / "planner_costs.png"))
    return paths


def _grouped_bars(ax, cases, modes, values, ylabel):
    width = 0.8 / max(len(modes), 1)
    x = np.arange(len(cases))
    for i, mode in enumerate(modes):
        ax.bar(x + (i - (len(modes) - 1) / 2) * width, [values.get((c, mode), np.nan) for c in cases], width,
               label=MODE_LABELS.get(mode, mode))
    ax.set_xticks(x, cases)
    ax.set_ylabel(ylabel)
    ax.grid(alpha=0.3, axis="y")


def sweep_figures(cells, error_traces, factor_cells, out_dir) -> list:
    """cells: rows of the case x trajectory table (dicts with case, mode, rmse_position,
    rmse_velocity, usv_mas, usv_matr); error_traces: {(case, mode): (t, mean AE pos)};
    factor_cells: {factor: rows with value, case, rmse_position, rmse_velocity, usv_mas, usv_matr}."""
    out_dir = pathlib.Path(out_dir)
    paths = []
    cases = sorted({c["case"] for c in cells})
    modes = [m for m in MODE_LABELS if any(c["mode"] == m for c in cells)]
    if cells:
        n = len(cases)
        fig, axes = plt.subplots(1, n, figsize=(3.2 * n, 3.2), squeeze=False)
        for ax, case in zip(axes[0], cases):
            for mode in modes:
                if (case, mode) in error_traces:
                    t, ae = error_traces[(case, mode)]
                    ax.plot(t, ae, lw=1, label=MODE_LABELS[mode])
            ax.set_title(case)
            ax.set_xlabel("time [s]")
            ax.set_yscale("log")
            ax.grid(alpha=0.3)
        axes[0][0].set_ylabel("mean position AE [m]")
        axes[0][-1].legend(fontsize=7)
        paths.append(_save(fig, out_dir / "fig6_ae_over_time.png"))
        for name, keys, labels in (("fig7_mas_matr.png", ("usv_mas", "usv_matr"), ("USV MAS [m/s]", "USV MATR [rad/s]")),
                                   ("fig8_rmse.png", ("rmse_position", "rmse_velocity"),
                                    ("RMSE position [m]", "RMSE velocity [m/s]"))):
            fig, axes = plt.subplots(2, 1, figsize=(8, 6))
            for ax, key, label in zip(axes, keys, labels):
                _grouped_bars(ax, cases, modes, {(c["case"], c["mode"]): c[key] for c in cells}, label)
            axes[0].legend(fontsize=7, ncol=3)
            paths.append(_save(fig, out_dir / name))
    if factor_cells:
        factors = list(factor_cells)
        for name, keys, labels in (("fig9_energy_vs_factors.png", ("usv_mas", "usv_matr"), ("USV MAS [m/s]", "USV MATR [rad/s]")),
                                   ("fig10_rmse_vs_factors.png", ("rmse_position", "rmse_velocity"),
                                    ("RMSE position [m]", "RMSE velocity [m/s]"))):
            fig, axes = plt.subplots(2, len(factors), figsize=(3.2 * len(factors), 5.5), squeeze=False)
            for j, factor in enumerate(factors):
                rows = factor_cells[factor]
                for case in sorted({r["case"] for r in rows}):
                    sel = sorted((r for r in rows if r["case"] == case), key=lambda r: r["value"])
                    for i, key in enumerate(keys):
                        axes[i][j].plot([r["value"] for r in sel], [r[key] for r in sel], "o-", ms=3, label=case)
                for i, label in enumerate(labels):
                    axes[i][j].grid(alpha=0.3)
                    if j == 0:
                        axes[i][j].set_ylabel(label)
                axes[1][j].set_xlabel(factor)
            axes[0][-1].legend(fontsize=7)
            paths.append(_save(fig, out_dir / name))
    return paths
