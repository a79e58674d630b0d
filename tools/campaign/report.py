"""``yoyo campaign report``: the campaign table as plots, a sensitivity ranking and ``report.md``.

Outcomes: *success* (the closed loop ended ``ok``: the trick held for the whole duration) and
the rms relative θ̇ estimation error after the 3rd bottom. ``failed`` scenarios (the code
raised) are counted and listed but take no part in the statistics.

Sensitivity: the first-order variance-based (Sobol) index of each factor, estimated from the
given Latin-hypercube sample by the correlation ratio: S_i ≈ Var(E[Y | X_i]) / Var(Y), with
E[Y | X_i] the mean of Y in B equal-count bins of X_i (each value of a grid factor is a bin),
corrected for its expectation (B - 1) / (N - 1) when X_i has no effect (so 0 means "no
detectable effect"). This reads a non-monotone effect (a mismatch that breaks the loop on both
sides) that a linear or rank regression coefficient misses; the Spearman rank correlation is
given beside it for the direction. Why not Saltelli's Sobol estimator
(``scipy.stats.sobol_indices``): it needs its own sample design (N (d + 2) runs on paired
matrices) and calls the model itself, while a campaign is one LHS design already run; the
given-data estimator uses the runs there are.
"""

from __future__ import annotations

import io
import json
import math
import os
import tempfile
from pathlib import Path

import numpy as np

__all__ = ["write_report", "first_order_index", "bin_edges", "wilson"]

#: Binned statistics use at most this many bins per factor (and at least 3 per bin on average).
MAX_BINS = 8
#: Bins per axis of the heatmap.
HEAT_BINS = 5
#: An ok run (a success: the trick held) whose rms θ̇ error is above this lost its observer [-].
OK_OBSERVER_LOST_RMS = 1.0


def _atomic_write(path: Path, data: bytes) -> None:
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def _save(fig, path: Path) -> None:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=150, bbox_inches="tight")
    _atomic_write(path, buf.getvalue())


def wilson(k: int, n: int) -> tuple[float, float]:
    """95 % Wilson score interval of a proportion k / n (scipy's ``binomtest``)."""
    from scipy.stats import binomtest

    ci = binomtest(k, n).proportion_ci(confidence_level=0.95, method="wilson")
    return float(ci.low), float(ci.high)


def bin_edges(x: np.ndarray, n_bins: int) -> np.ndarray:
    """Equal-count bin edges of x (quantiles; duplicates merged)."""
    edges = np.unique(np.quantile(x, np.linspace(0.0, 1.0, n_bins + 1)))
    return edges if edges.size >= 2 else np.array([x.min(), x.max() + 1e-300])


def _bin_index(x: np.ndarray, edges: np.ndarray) -> np.ndarray:
    return np.clip(np.searchsorted(edges, x, side="right") - 1, 0, edges.size - 2)


def first_order_index(groups: np.ndarray, y: np.ndarray) -> float | None:
    """Bias-corrected correlation ratio of y on the group labels (see the module docstring).

    Returns None when y does not vary or there is only one group.
    """
    y = np.asarray(y, dtype=float)
    labels, inv = np.unique(groups, return_inverse=True)
    n, b = y.size, labels.size
    total = float(np.sum((y - y.mean()) ** 2))
    if n < 3 or b < 2 or total <= 0:
        return None
    means = np.bincount(inv, weights=y) / np.bincount(inv)
    between = float(np.sum(np.bincount(inv) * (means - y.mean()) ** 2))
    eta2 = between / total
    null = (b - 1) / (n - 1)
    return float(max(0.0, (eta2 - null) / (1.0 - null))) if null < 1 else None


# ----------------------------------------------------------------------------------------------
# The table


class _Factor:
    """One factor's column, ready to bin and to plot."""

    def __init__(self, info: dict, values: list, base):
        self.key, self.kind, self.args = info["key"], info["kind"], info["args"]
        self.grid = self.kind == "values"
        self.raw = values
        self.relative = self.kind == "relative" and isinstance(base, (int, float)) and base
        if self.grid:
            self.labels = [json.dumps(v) if not isinstance(v, str) else v for v in self.args]
            lookup = {lab: i for i, lab in enumerate(self.labels)}
            self.x = np.array([lookup.get(v if isinstance(v, str) else json.dumps(v), -1)
                               for v in values], dtype=float)
        else:
            x = np.array(values, dtype=float)
            self.x = 100.0 * (x / base - 1.0) if self.relative else x
        self.log = self.kind == "loguniform"

    @property
    def label(self) -> str:
        if self.relative:
            return f"{self.key}: model / true − 1 [%]"
        return self.key

    def groups(self, mask: np.ndarray, n_bins: int) -> tuple[np.ndarray, list[str], np.ndarray]:
        """(group index per selected row, group labels, group x positions)."""
        x = self.x[mask]
        if self.grid:
            return x.astype(int), self.labels, np.arange(len(self.labels), dtype=float)
        edges = bin_edges(x, n_bins)
        idx = _bin_index(x, edges)
        centres = np.array([np.median(x[idx == i]) if np.any(idx == i) else np.nan
                            for i in range(edges.size - 1)])
        labels = [f"{a:.3g}..{b:.3g}" for a, b in zip(edges[:-1], edges[1:])]
        return idx, labels, centres


def _load(store, only: dict[str, str] | None = None) -> dict:
    from yoyo.tools.campaign.store import grid_subset, row_counts

    meta = dict(store.meta(), only=only or {})
    rows = store.rows()
    base = meta["base"]
    overrides = {sid: json.loads(ov) for sid, ov in
                 store.conn.execute("SELECT id, overrides FROM scenarios")}
    if only:
        rows = grid_subset(meta, rows, overrides, only)
    factors = []
    for info in meta["factors"]:
        key = info["key"]
        if key in meta["only"]:
            continue
        parts = key.split(".")
        b = base.get(key)
        if b is None and parts[:2] == ["model", "params"]:
            b = base.get(f"yoyo.{parts[-1]}")
        values = [overrides[r["id"]][key] for r in rows]
        factors.append(_Factor(info, values, b))
    counts = row_counts(rows) if only else store.counts()
    return {"meta": meta, "rows": rows, "factors": factors, "overrides": overrides, "counts": counts}


# ----------------------------------------------------------------------------------------------
# Plots


def _figure(n_panels: int, ncols: int = 4, w: float = 3.4, h: float = 2.7):
    from matplotlib.figure import Figure

    ncols = max(1, min(ncols, n_panels))
    nrows = math.ceil(n_panels / ncols)
    fig = Figure(figsize=(w * ncols, h * nrows), layout="constrained")
    axes = fig.subplots(nrows, ncols, squeeze=False).ravel()
    for ax in axes[n_panels:]:
        ax.set_visible(False)
    return fig, axes


def _style_x(ax, f: _Factor, labels, pos) -> None:
    if f.grid:
        ax.set_xticks(pos, labels, rotation=30 if max(map(len, labels)) > 6 else 0)
        ax.set_xlim(-0.5, len(labels) - 0.5)
    elif f.log:
        from matplotlib.ticker import NullFormatter

        ax.set_xscale("log")
        ax.xaxis.set_minor_formatter(NullFormatter())       # minor labels overlap
    ax.tick_params(which="both", labelsize=7)
    ax.set_xlabel(f.label, fontsize=8)


def _plot_success(t: dict, mask: np.ndarray, success: np.ndarray, n_bins: int, path: Path) -> None:
    fs = t["factors"]
    fig, axes = _figure(len(fs))
    for ax, f in zip(axes, fs):
        g, labels, pos = f.groups(mask, n_bins)
        y = success[mask]
        for i in range(len(labels)):
            sel = g == i
            n = int(sel.sum())
            if not n:
                continue
            k = int(y[sel].sum())
            lo, hi = wilson(k, n)
            ax.errorbar(pos[i], k / n, yerr=[[k / n - lo], [hi - k / n]], fmt="o", color="C0",
                        capsize=3, ms=4)
            ax.annotate(f"{n}", (pos[i], hi), textcoords="offset points", xytext=(0, 3),
                        ha="center", fontsize=6, color="0.35")
        ax.set_ylim(-0.05, 1.12)
        ax.set_ylabel("success rate", fontsize=8)
        ax.grid(alpha=0.3)
        ax.tick_params(labelsize=7)
        _style_x(ax, f, labels, pos)
    fig.suptitle("Success rate (trick held to the end) per factor bin, 95 % Wilson interval; "
                 "numbers: scenarios per bin", fontsize=9)
    _save(fig, path)


def _plot_error(t: dict, mask: np.ndarray, err: np.ndarray, n_bins: int, path: Path) -> None:
    fs = t["factors"]
    fig, axes = _figure(len(fs))
    for ax, f in zip(axes, fs):
        g, labels, pos = f.groups(mask, n_bins)
        y = err[mask]
        for i in range(len(labels)):
            yy = y[g == i]
            if not yy.size:
                continue
            q1, med, q3 = np.percentile(yy, [25, 50, 75])
            ax.errorbar(pos[i], med, yerr=[[med - q1], [q3 - med]], fmt="s", color="C1",
                        capsize=3, ms=4)
            ax.annotate(f"{yy.size}", (pos[i], q3), textcoords="offset points", xytext=(0, 3),
                        ha="center", fontsize=6, color="0.35")
        ax.set_yscale("log")
        ax.set_ylabel("rms θ̇ error [-]", fontsize=8)
        ax.grid(alpha=0.3, which="both")
        ax.tick_params(labelsize=7)
        _style_x(ax, f, labels, pos)
    fig.suptitle("Relative θ̇ estimation error (rms after the 3rd bottom) per factor bin: median "
                 "and interquartile range; numbers: scenarios per bin", fontsize=9)
    _save(fig, path)


def _plot_heatmap(fx: _Factor, fy: _Factor, mask: np.ndarray, z: np.ndarray, what: str,
                  path: Path) -> None:
    from matplotlib.figure import Figure

    gx, lx, _ = fx.groups(mask, HEAT_BINS)
    gy, ly, _ = fy.groups(mask, HEAT_BINS)
    zz = z[mask]
    grid = np.full((len(ly), len(lx)), np.nan)
    counts = np.zeros((len(ly), len(lx)), dtype=int)
    for i in range(len(ly)):
        for j in range(len(lx)):
            sel = (gy == i) & (gx == j)
            counts[i, j] = int(sel.sum())
            if counts[i, j]:
                grid[i, j] = np.mean(zz[sel]) if what == "success" else np.median(zz[sel])
    fig = Figure(figsize=(6.4, 5.0), layout="constrained")
    ax = fig.subplots()
    if what == "success":
        im = ax.imshow(grid, origin="lower", cmap="RdYlGn", vmin=0, vmax=1, aspect="auto")
        label = "success rate"
    else:
        from matplotlib.colors import LogNorm

        im = ax.imshow(grid, origin="lower", cmap="viridis", aspect="auto", norm=LogNorm())
        label = "median rms θ̇ error [-]"
    for i in range(len(ly)):
        for j in range(len(lx)):
            txt = "–" if not counts[i, j] else (f"{grid[i, j]:.2f}\nn={counts[i, j]}" if what == "success"
                                                 else f"{grid[i, j]:.2g}\nn={counts[i, j]}")
            ax.text(j, i, txt, ha="center", va="center", fontsize=7)
    ax.set_xticks(range(len(lx)), lx, rotation=30, fontsize=7)
    ax.set_yticks(range(len(ly)), ly, fontsize=7)
    ax.set_xlabel(fx.label)
    ax.set_ylabel(fy.label)
    fig.colorbar(im, ax=ax, label=label)
    ax.set_title(f"{label} over the two most influential factors", fontsize=9)
    _save(fig, path)


def _plot_errors(ok: np.ndarray, err: np.ndarray, bias: np.ndarray, path: Path) -> None:
    from matplotlib.figure import Figure

    fig = Figure(figsize=(9.0, 3.4), layout="constrained")
    a1, a2 = fig.subplots(1, 2)
    have = np.isfinite(err)
    if np.any(have & (err > 0)):
        pos = err[have & (err > 0)]
        bins = np.geomspace(pos.min(), pos.max() * 1.0001, 30) if pos.min() < pos.max() else 10
        a1.hist([err[have & ok & (err > 0)], err[have & ~ok & (err > 0)]], bins=bins, stacked=True,
                color=["C0", "C3"], label=["ok", "lost / plant-error"])
        a1.set_xscale("log")
        a1.legend(fontsize=7)
    a1.set_xlabel("rms relative θ̇ error after the 3rd bottom [-]")
    a1.set_ylabel("scenarios")
    hb = np.isfinite(bias)
    if np.any(hb):
        a2.hist([bias[hb & ok], bias[hb & ~ok]], bins=30, stacked=True, color=["C0", "C3"],
                label=["ok", "lost / plant-error"])
        a2.axvline(0.0, color="k", lw=0.8)
        a2.legend(fontsize=7)
    a2.set_xlabel("bias: mean relative θ̇ error along the spin (> 0: too fast) [-]")
    for a in (a1, a2):
        a.grid(alpha=0.3)
    fig.suptitle("Distribution of the θ̇ estimation errors", fontsize=9)
    _save(fig, path)


def _plot_survival(t_end: np.ndarray, duration: float, path: Path) -> None:
    from matplotlib.figure import Figure

    fig = Figure(figsize=(5.0, 3.4), layout="constrained")
    ax = fig.subplots()
    ts = np.sort(t_end)
    frac = 1.0 - np.arange(1, ts.size + 1) / ts.size
    ax.step(np.concatenate([[0.0], ts]), np.concatenate([[1.0], frac]), where="post")
    ax.set_xlim(0, duration)
    ax.set_ylim(0, 1.02)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("fraction still holding the trick")
    ax.grid(alpha=0.3)
    ax.set_title("Survival: scenarios not yet lost (loss at the last detected bottom)", fontsize=9)
    _save(fig, path)


# ----------------------------------------------------------------------------------------------
# The report


def _fmt(v, spec=".3g") -> str:
    return "–" if v is None or (isinstance(v, float) and not math.isfinite(v)) else format(v, spec)


def _value_text(v) -> str:
    return f"{v:.4g}" if isinstance(v, float) else json.dumps(v)


def write_report(store, out: str | os.PathLike, worst: int = 10, only: dict[str, str] | None = None) -> dict:
    """Write ``report.md`` and the PNG plots of the campaign in ``store`` into ``out``; with
    ``only`` ({grid factor: value}), of the scenarios with those values alone.

    Returns the JSON result: ``report``, ``plots`` (file names), ``summary`` (counts, success
    rate and its 95 % interval, error percentiles), ``sensitivity`` (per factor: ``S_success``,
    ``S_error``, ``rho_success``, ``rho_error``; sorted by influence), ``worst`` (rows with the
    replay command).
    """
    t = _load(store, only)                 # before the directory: a bad --only leaves nothing
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    o = _outcomes(t)
    sens = _sensitivity(t["factors"], o)
    plots, heat_what = _write_plots(t, o, sens, out)
    worst_rows, failed = _worst(t, o, str(store.directory), worst)
    md = _markdown(t["meta"], str(store.directory), o["summary"], sens, plots, heat_what, worst_rows,
                   failed, o["n_bins"])
    _atomic_write(out / "report.md", md.encode())
    _print_summary(t["meta"], o["summary"], sens)
    return {"report": str(out / "report.md"), "plots": plots, "summary": o["summary"],
            "sensitivity": sens, "worst": worst_rows, "failed": failed}


def _outcomes(t: dict) -> dict:
    """Per scenario: ``status``, ``finished`` (ok, lost or plant-error), ``success`` (ok),
    ``err``, ``bias`` (rms and mean relative θ̇ error, NaN when none) and ``has_err``; the run
    ``duration`` [s], the ``summary`` of the result and ``n`` (finished), ``n_bins``."""
    rows, meta = t["rows"], t["meta"]
    status = np.array([r["status"] or "" for r in rows])
    finished = np.isin(status, ["ok", "lost", "plant-error"])
    n = int(finished.sum())
    success = status == "ok"
    err = np.array([np.nan if r["theta_dot_error_rms"] is None else r["theta_dot_error_rms"]
                    for r in rows])
    bias = np.array([np.nan if r["theta_dot_error_bias"] is None else r["theta_dot_error_bias"]
                     for r in rows])
    counts = t["counts"]
    k = int(success[finished].sum())
    rate_ci = wilson(k, n) if n else (None, None)
    has_err = finished & np.isfinite(err)
    losses: dict[str, int] = {}
    for r, fin, ok in zip(rows, finished, success):
        if fin and not ok:
            cls = r.get("loss_class") or "unclassified"
            losses[cls] = losses.get(cls, 0) + 1
    lost_ok = [r["id"] for r, ok, e in zip(rows, success, err) if ok and e > OK_OBSERVER_LOST_RMS]
    summary = {**counts, "finished": n, "success_rate": k / n if n else None, "losses": losses,
               "ok_observer_lost": lost_ok, "success_rate_ci95": list(rate_ci),
               "error_rms_percentiles": ({p: float(np.percentile(err[has_err], p))
                                          for p in (50, 90, 100)} if has_err.any() else {})}
    return {"status": status, "finished": finished, "n": n, "success": success, "err": err,
            "bias": bias, "has_err": has_err, "duration": float(meta["spec"]["duration"]),
            "summary": summary, "n_bins": int(max(2, min(MAX_BINS, n // 3 if n else 2)))}


def _sensitivity(fs: list[_Factor], o: dict) -> list[dict]:
    """Per factor: the first-order indices and Spearman correlations of success and of log10
    of the error (see the module docstring), most influential first."""
    from scipy.stats import spearmanr

    finished, success, has_err, err = o["finished"], o["success"], o["has_err"], o["err"]
    n, n_bins = o["n"], o["n_bins"]
    sens = []
    for f in fs:
        s_ok = s_err = r_ok = r_err = None
        if n:
            g, _, _ = f.groups(finished, n_bins)
            s_ok = first_order_index(g, success[finished].astype(float))
            if not f.grid and success[finished].any() and not success[finished].all():
                r_ok = float(spearmanr(f.x[finished], success[finished]).statistic)
        if has_err.sum() >= 3:
            g, _, _ = f.groups(has_err, n_bins)
            le = np.log10(np.maximum(err[has_err], 1e-12))
            s_err = first_order_index(g, le)
            if not f.grid and np.ptp(le) > 0:
                r_err = float(spearmanr(f.x[has_err], le).statistic)
        sens.append({"factor": f.key, "kind": f.kind, "args": list(f.args), "S_success": s_ok,
                     "S_error": s_err, "rho_success": r_ok, "rho_error": r_err})
    order = sorted(range(len(fs)), key=lambda i: (-(sens[i]["S_success"] or 0.0),
                                                  -(sens[i]["S_error"] or 0.0)))
    return [sens[i] for i in order]


def _write_plots(t: dict, o: dict, sens: list[dict], out: Path) -> tuple[dict, str | None]:
    """Write the PNG plots there is data for into ``out``: ({key: file name}, what the heatmap
    shows: 'success', 'error' or None)."""
    fs = t["factors"]
    finished, success, has_err, err = o["finished"], o["success"], o["has_err"], o["err"]
    n, n_bins, duration = o["n"], o["n_bins"], o["duration"]
    plots = {}
    if n and fs:
        _plot_success(t, finished, success, n_bins, out / "success_vs_factors.png")
        plots["success_vs_factors"] = "success_vs_factors.png"
    if has_err.any() and fs:
        _plot_error(t, has_err, err, n_bins, out / "error_vs_factors.png")
        plots["error_vs_factors"] = "error_vs_factors.png"
    heat_what = None
    if len(fs) >= 2 and n:
        varies = success[finished].any() and not success[finished].all()
        heat_what = "success" if varies or not has_err.any() else "error"
        if heat_what == "error":
            order = sorted(range(len(fs)), key=lambda i: -(sens[i]["S_error"] or 0.0))
            pair = [next(f for f in fs if f.key == sens[i]["factor"]) for i in order[:2]]
            mask, z = has_err, err
        else:
            pair = [next(f for f in fs if f.key == s["factor"]) for s in sens[:2]]
            mask, z = finished, success.astype(float)
        _plot_heatmap(pair[0], pair[1], mask, z, heat_what, out / "heatmap.png")
        plots["heatmap"] = "heatmap.png"
    if has_err.any():
        _plot_errors(success, err, o["bias"], out / "error_distribution.png")
        plots["error_distribution"] = "error_distribution.png"
    if n:
        t_end = np.array([duration if s == "ok" else (r["t_loss"] or 0.0)
                          for s, r in zip(o["status"], t["rows"])])[finished]
        _plot_survival(t_end, duration, out / "survival.png")
        plots["survival"] = "survival.png"
    return plots, heat_what


def _worst(t: dict, o: dict, directory: str, worst: int) -> tuple[list[dict], list[dict]]:
    """(the ``worst`` finished scenarios: lost earliest first, then the largest errors; the
    failed ones), each with its replay command."""
    rows, finished, success, err = t["rows"], o["finished"], o["success"], o["err"]
    ranked = sorted((i for i in range(len(rows)) if finished[i]),
                    key=lambda i: (success[i], rows[i]["t_loss"] if not success[i] else 0.0,
                                   -(err[i] if np.isfinite(err[i]) else -1.0)))
    worst_rows = []
    for i in ranked[:worst]:
        r = rows[i]
        ov = t["overrides"][r["id"]]
        worst_rows.append({"id": r["id"], "status": r["status"], "reason": r["reason"],
                           "t_loss": r["t_loss"], "theta_dot_error_rms": r["theta_dot_error_rms"],
                           "overrides": ov, "seed": r["seed"],
                           "replay": f"yoyo campaign replay {directory} {r['id']}"})
    failed = [{"id": r["id"], "reason": r["reason"],
               "replay": f"yoyo campaign replay {directory} {r['id']}"}
              for r in rows if r["status"] == "failed"]
    return worst_rows, failed


def _losses_text(losses: dict) -> str:
    """'class count, ...', the most frequent first."""
    return ", ".join(f"{k} {v}" for k, v in sorted(losses.items(), key=lambda kv: -kv[1]))


def _print_summary(meta: dict, summary: dict, sens: list[dict]) -> None:
    lo, hi = summary["success_rate_ci95"]
    rate = summary["success_rate"]
    only = "".join(f", only {k} = {v}" for k, v in meta["only"].items())
    print(f"campaign {meta['name']}{only}: {summary['finished']} finished of {summary['total']} "
          f"(failed {summary['failed']}, pending {summary['pending']}); success "
          + (f"{rate:.1%} [{lo:.1%}, {hi:.1%}]" if rate is not None else "n/a"))
    if summary["error_rms_percentiles"]:
        p = summary["error_rms_percentiles"]
        print(f"  rms θ̇ error: median {p[50]:.2%}, 90th percentile {p[90]:.2%}, max {p[100]:.2%}")
    if summary.get("losses"):
        print("  not ok: " + _losses_text(summary["losses"]))
    if lost := summary.get("ok_observer_lost"):
        print(f"  ok with the observer lost (rms θ̇ error > {OK_OBSERVER_LOST_RMS:.0%}): {len(lost)}")
    w = max([len(s["factor"]) for s in sens] + [6])
    print(f"  {'factor':<{w}}  {'S_success':>9}  {'S_error':>8}  {'ρ_success':>9}  {'ρ_error':>8}")
    for s in sens:
        print(f"  {s['factor']:<{w}}  {_fmt(s['S_success'], '.3f'):>9}  {_fmt(s['S_error'], '.3f'):>8}  "
              f"{_fmt(s['rho_success'], '+.2f'):>9}  {_fmt(s['rho_error'], '+.2f'):>8}")


def _markdown(meta, directory, summary, sens, plots, heat_what, worst_rows, failed, n_bins) -> str:
    """The text of ``report.md``."""
    L = (_md_outcome(meta, directory, summary) + _md_sensitivity(sens, n_bins)
         + _md_plots(plots, heat_what) + _md_worst(worst_rows, failed))
    return "\n".join(L)


def _md_outcome(meta: dict, directory: str, summary: dict) -> list[str]:
    """Lines of the title, the campaign's facts and the outcome section."""
    spec = meta["spec"]
    lo, hi = summary["success_rate_ci95"]
    rate = summary["success_rate"]
    only = " and ".join(f"{k} = {v}" for k, v in meta["only"].items())
    L = [f"# Campaign `{meta['name']}`" + (f", only {only}" if only else ""), ""]
    if meta.get("description"):
        L += [meta["description"], ""]
    L += [f"- directory: `{directory}`; spec: `{meta['source']}`; code version `{meta['code_version']}`",
          f"- {summary['total']} scenarios ({spec['samples']} draws x grid x {spec['seeds']} seed(s)), "
          f"{spec['duration']:g} s each on the {spec['plant']} plant",
          f"- finished {summary['finished']}, failed (raised) {summary['failed']}, pending "
          f"{summary['pending']}; by status: "
          + ", ".join(f"{k} {v}" for k, v in summary["by_status"].items()), ""]
    L += ["## Outcome", ""]
    if rate is not None:
        L += [f"Success (the closed loop held the trick for the whole {spec['duration']:g} s): "
              f"**{rate:.1%}** of {summary['finished']} (95 % Wilson interval {lo:.1%} – {hi:.1%}).", ""]
    if summary["error_rms_percentiles"]:
        p = summary["error_rms_percentiles"]
        L += [f"rms relative θ̇ estimation error after the 3rd bottom: median {p[50]:.2%}, "
              f"90th percentile {p[90]:.2%}, max {p[100]:.2%}.", ""]
    if summary.get("losses"):
        L += ["Why the runs that were not ok ended (`loss_class`, the rules of "
              "`yoyo.tools.campaign.metrics.loss_class`): " + _losses_text(summary["losses"]) + ".", ""]
    if lost := summary.get("ok_observer_lost"):
        L += [f"Ok (a success) with the observer lost (rms θ̇ error > {OK_OBSERVER_LOST_RMS:.0%}): "
              f"{len(lost)} (" + ", ".join(f"`{k[:8]}`" for k in lost) + ").", ""]
    return L


def _md_sensitivity(sens: list[dict], n_bins: int) -> list[str]:
    """Lines of the sensitivity section: what S and ρ are, and the table."""
    L = ["## Sensitivity", "",
         "First-order variance-based index S of each factor, estimated from the Latin-hypercube "
         f"sample by the correlation ratio over {n_bins} equal-count bins (each value of a grid "
         "factor is a bin) and corrected for its value under no effect, so 0 is \"no "
         "detectable effect\" and 1 \"explains all the variance\"; for success (0/1) and for "
         "log10 of the rms θ̇ error. ρ: Spearman rank correlation (the direction of a monotone "
         "effect; near 0 with a large S means a non-monotone effect, e.g. breaking on both "
         "sides of the true value).", "",
         "| factor | values | S success | S error | ρ success | ρ error |",
         "|---|---|---|---|---|---|"]
    for s in sens:
        vals = f"{s['kind']} {json.dumps(s['args'])}"
        L.append(f"| `{s['factor']}` | {vals} | {_fmt(s['S_success'], '.3f')} | "
                 f"{_fmt(s['S_error'], '.3f')} | {_fmt(s['rho_success'], '+.2f')} | "
                 f"{_fmt(s['rho_error'], '+.2f')} |")
    L.append("")
    return L


def _md_plots(plots: dict, heat_what: str | None) -> list[str]:
    """Lines of the plots section: each plot with its caption."""
    captions = {
        "success_vs_factors": "Success rate per factor bin (95 % Wilson interval; the number "
                              "above each point is the count of scenarios in its bin).",
        "error_vs_factors": "rms relative θ̇ error after the 3rd bottom per factor bin (median "
                            "and interquartile range, count above).",
        "heatmap": ("Success rate" if heat_what == "success" else "Median rms θ̇ error (success "
                    "does not vary)") + " over the two most influential factors (n per cell).",
        "error_distribution": "Distribution of the rms θ̇ error and of its bias (mean error "
                              "along the true spin direction: > 0 the observer overestimates "
                              "the speed), ok and lost runs stacked.",
        "survival": "Fraction of scenarios still holding the trick against time (a lost run "
                    "counts as lost at its last detected bottom).",
    }
    L = ["## Plots", ""]
    for key, fname in plots.items():
        L += [f"![{key}]({fname})", "", captions[key], ""]
    return L


def _md_worst(worst_rows: list[dict], failed: list[dict]) -> list[str]:
    """Lines of the worst-scenarios table and of the failed scenarios."""
    L = ["## Worst scenarios", "",
         "Lost earliest first, then the largest θ̇ errors. Replay one with its Rerun recording "
         "(real vs virtual) with the command beside it.", "",
         "| id | status | t_loss [s] | rms θ̇ error | factors | replay |", "|---|---|---|---|---|---|"]
    for w in worst_rows:
        fac = ", ".join(f"{k}={_value_text(v)}" for k, v in w["overrides"].items())
        L.append(f"| `{w['id']}` | {w['status']} | {_fmt(w['t_loss'], '.2f')} | "
                 f"{_fmt(w['theta_dot_error_rms'], '.2%')} | {fac} | `{w['replay']}` |")
    L.append("")
    if failed:
        L += ["## Failed scenarios (the code raised)", ""]
        L += [f"- `{f['id']}`: {f['reason']} — `{f['replay']}`" for f in failed]
        L.append("")
    return L
