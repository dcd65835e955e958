"""Report plots: what a run has learned and how it went, as PNG files.

Per skill, ``SKILL-coverage.png`` (the task parameters its successes reached, the verified
range and the paper's) and ``SKILL-success.png`` (the success rate along the run, phase by
phase); for the run, ``throughput.png`` (trials per second along the run). Everything is read
from the log and the model files with SQL; nothing here simulates.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from acrocur import report as report_mod
from acrocur.experience_log import LEARNED_SQL, connect
from acrocur.skills.base import SYMBOLS, UNITS

SUCCESS_WINDOW = 100  # trials in the success rate's moving window
DPI = 110
PHASE_COLOURS = {"achieve": "#f2e2c4", "explore": "#d9e8f5", "generalize": "#dcefd8"}


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path)
    _pyplot().close(fig)
    return path


def write_plots(run_dir: Path, out_dir: Path) -> list[Path]:
    """Write the run's plots into ``out_dir``; returns their paths."""
    doc = report_mod.build(run_dir)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    con = connect(run_dir)
    try:
        written = []
        for skill, entry in doc["skills"].items():
            if not entry["total"]:
                continue  # not attempted: nothing to draw
            written.append(_coverage(con, out_dir, skill, entry))
            written.append(_success(con, out_dir, skill))
        written.append(_throughput(con, out_dir, doc))
    finally:
        con.close()
    return written


def _coverage(con, out_dir: Path, skill: str, entry: dict) -> Path:
    plt = _pyplot()
    params = list(entry.get("paper") or {}) or ["speed"]
    fig, axes = plt.subplots(len(params), 1, figsize=(7.5, 2.6 * len(params)), dpi=DPI)
    axes = np.atleast_1d(axes)
    for ax, param in zip(axes, params, strict=True):
        rows = con.execute(
            f"SELECT phase, {param} FROM experiences "
            f"WHERE skill = ? AND success AND {param} IS NOT NULL",
            [skill],
        ).fetchall()
        values = {p: [v for ph, v in rows if ph == p] for p in ("explore", "generalize")}
        others = [v for ph, v in rows if ph not in values]
        everything = [v for _, v in rows]
        unit = UNITS.get(param, "")
        if everything:
            bins = np.linspace(min(everything), max(everything), 40)
            stacked = [values["explore"], values["generalize"], others]
            ax.hist(
                stacked,
                bins=bins,
                stacked=True,
                color=["#4072bf", "#5aa65a", "#b0b0b0"],
                label=["explore", "generalize (verification)", "achieve / other"],
            )
        lanes = [
            ("paper", entry.get("paper"), "#7a7a7a"),
            ("verified", entry.get("range"), "#d97333"),
        ]
        top = ax.get_ylim()[1]
        for i, (label, rng, colour) in enumerate(lanes):
            if rng and param in rng:
                lo, hi = rng[param]
                y = top * (1.08 + 0.16 * i)
                ax.plot([lo, hi], [y, y], color=colour, lw=4, solid_capstyle="butt")
                ax.text(
                    (lo + hi) / 2,
                    y + 0.03 * top,
                    f"{label} {lo:.2f}–{hi:.2f} {unit}",
                    ha="center",
                    va="bottom",
                    fontsize=8,
                )
        ax.set_ylim(0, top * 1.45)
        ax.set_xlabel(f"{param} {SYMBOLS.get(param, '')} achieved ({unit})")
        ax.set_ylabel("successful trials")
        ax.legend(loc="upper left", fontsize=7, frameon=False)
    axes[0].set_title(f"{skill}: what the successes reached, beside the verified and paper ranges")
    return _save(fig, out_dir / f"{skill}-coverage.png")


def _success(con, out_dir: Path, skill: str) -> Path:
    plt = _pyplot()
    rows = con.execute(
        "SELECT trial_id, phase, success::int FROM experiences WHERE skill = ? ORDER BY trial_id",
        [skill],
    ).fetchall()
    ids = np.array([r[0] for r in rows])
    ok = np.array([r[2] for r in rows], dtype=float)
    window = max(1, min(SUCCESS_WINDOW, len(ok)))
    rate = np.convolve(ok, np.ones(window) / window, mode="valid") * 100
    fig, ax = plt.subplots(figsize=(7.5, 3.0), dpi=DPI)
    for phase in dict.fromkeys(r[1] for r in rows):
        span = [r[0] for r in rows if r[1] == phase]
        ax.axvspan(min(span), max(span) + 1, color=PHASE_COLOURS.get(phase, "#eeeeee"), lw=0)
        ax.text((min(span) + max(span)) / 2, 103, phase, ha="center", fontsize=8)
    if len(rate):
        ax.plot(ids[window - 1 :], rate, color="#333333", lw=1.2)
    ax.set_ylim(0, 110)
    ax.set_xlabel("trial")
    ax.set_ylabel(f"success rate (%), last {window} trials")
    ax.set_title(f"{skill}: success rate along the run")
    return _save(fig, out_dir / f"{skill}-success.png")


def _throughput(con, out_dir: Path, doc: dict) -> Path:
    plt = _pyplot()
    rows = con.execute(
        "SELECT batch, count(*), max(trial_id), epoch(min(created_at)) FROM experiences "
        f"WHERE {LEARNED_SQL} GROUP BY batch ORDER BY batch"
    ).fetchall()
    fig, ax = plt.subplots(figsize=(7.5, 3.0), dpi=DPI)
    # A batch's rows share the time it was written: its rate is its trials over the time
    # since the batch before (the first batch has no such time).
    xs, rates = [], []
    for (_, _, _, t0), (_, n, last, t1) in zip(rows, rows[1:], strict=False):
        if t1 > t0:
            xs.append(last)
            rates.append(n / (t1 - t0))
    if rates:
        ax.plot(xs, rates, marker=".", lw=1, color="#4072bf")
    mean = doc.get("trials_per_s")
    if mean:
        ax.axhline(mean, color="#d97333", lw=1, ls="--", label=f"whole run {mean:.1f} trials/s")
        ax.legend(loc="lower right", fontsize=8, frameon=False)
    ax.set_ylim(bottom=0)
    ax.set_xlabel("trial")
    ax.set_ylabel("trials/s")
    ax.set_title(f"throughput along the run ({doc['morphology']}, seed {doc['seed']})")
    return _save(fig, out_dir / "throughput.png")
