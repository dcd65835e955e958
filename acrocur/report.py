"""The state of a run, per skill: trials by phase, successes, verified range beside the paper's,
reliability. Read from the log (SQL) and the model files; nothing here simulates."""

from __future__ import annotations

import datetime as dt
from pathlib import Path
from typing import Any

from acrocur import robust, run_folder, skill_model
from acrocur.experience_log import LEARNED_SQL, PERFORM, TRAVERSE, UNLEARNED, connect
from acrocur.skills import SKILLS


def build(run_dir: Path) -> dict[str, Any]:
    doc = run_folder.read(run_dir)
    con = connect(run_dir)
    try:
        # the curriculum's trials; traversals and performs are asked for after, counted apart
        total, sim_time, first, last = con.execute(
            "SELECT count(*), coalesce(sum(sim_time ORDER BY trial_id), 0), min(created_at), "
            f"max(created_at) FROM experiences WHERE {LEARNED_SQL}"
        ).fetchone()
        rows = con.execute(
            "SELECT skill, phase, count(*), sum(success::int) FROM experiences "
            f"WHERE {LEARNED_SQL} GROUP BY ALL ORDER BY min(trial_id)"
        ).fetchall()
        apart = {
            skill: con.execute(
                "SELECT count(*), coalesce(sum(success::int), 0) FROM experiences WHERE skill = ?",
                [skill],
            ).fetchone()
            for skill in UNLEARNED
        }
        wall = _session_wall(con, doc.get("sessions", []))
        in_grid = {name: _successes_in_grid(con, name) for name in {r[0] for r in rows}}
    finally:
        con.close()
    skills: dict[str, Any] = {}
    for skill, phase, n, ok in rows:
        # "trials": per phase, in the order the phases ran; "total": their sum
        entry = skills.setdefault(skill, {"trials": {}, "total": 0, "successes": 0})
        entry["trials"][phase] = n
        entry["total"] += n
        entry["successes"] += int(ok or 0)
    for name in doc["skills"]:
        if name not in skills:
            needs = _lacking(run_dir, name)
            skills[name] = {
                "trials": {},
                "total": 0,
                "successes": 0,
                "range": {},  # no verified range: an empty one, the same type as any other
                "reliability": None,
                "robust_reliability": None,
                "status": "not attempted" + (f": needs {', '.join(needs)}" if needs else ""),
            }
    # in the curriculum's order, a skill not attempted among the rest (then any other rows)
    order = {name: i for i, name in enumerate(doc["skills"])}
    skills = dict(sorted(skills.items(), key=lambda item: order.get(item[0], len(order))))
    names = list(skills)
    for i, (name, entry) in enumerate(skills.items()):
        entry["paper"] = paper_range(name)
        if not entry["total"]:
            continue
        try:
            model = skill_model.load(run_dir, name)
        except skill_model.NoModel:
            # With no success there is nothing to fit: say so, rather than that a model may come
            # (a body that cannot stand on its foot finds no hop at all). A success outside the
            # grid explore searches (a roll backwards) is none to start from either.
            found, outside = in_grid.get(name, 0), entry["successes"] - in_grid.get(name, 0)
            if not found:
                status = no_success(entry["total"], outside)
            elif any(skills[later]["total"] for later in names[i + 1 :]):
                # the run went on past it: its successes gave no model (they can all come
                # before its own R, and its model answers from those after)
                status = f"no model from its {entry['successes']} successes"
            else:
                status = "no model yet"
            entry.update(range={}, reliability=None, robust_reliability=None, status=status)
            continue
        entry["range"] = model.range or {}
        if getattr(model, "performed", None):
            # hop's: the speeds performs hold, and the model's own (its actions from rest)
            entry["performed"] = model.performed
            entry["verified"] = model.verified_range
        entry["reliability"] = model.reliability
        entry["robust_reliability"] = model.robust.get("reliability")
        if model.robust:
            entry["robust"] = {k: v for k, v in model.robust.items() if k != "trials"}
        entry["validation_trials"] = model.validation.get("trials", 0)
        entry["anchors"] = len(getattr(model, "anchors", None) or getattr(model, "points", []))
        if getattr(model, "qualified", None):
            entry["qualified"] = model.qualified  # how its points held from real starts
        entry["status"] = status_of(model)
        # task parameters a request does not set (a hop-flip's or hop-roll's height), and what
        # they came to over the verified range
        follows = model.validation.get("follows") or {}
        if getattr(model, "free", ()):
            entry["follows"] = {k: follows.get(k) for k in model.free}
    if wall is None:  # a run from before sessions were kept: if it ran in one go
        wall = (last - first).total_seconds() if first is not None else 0.0
    return {
        "run": str(run_dir),
        "morphology": doc["morphology"]["name"],
        "seed": doc["seed"],
        "timestep": doc["timestep"],
        "budget": doc["trials"],
        "trials": int(total),
        "sim_time": float(sim_time),
        "skills": skills,
        "traversals": {"total": int(apart[TRAVERSE][0]), "crossed": int(apart[TRAVERSE][1])},
        "performs": {"total": int(apart[PERFORM][0]), "succeeded": int(apart[PERFORM][1])},
        # what produced the rows: the versions the run started with, and every later session
        # that ran with others of those that shape trials (run_folder.SHAPING)
        "versions": doc.get("versions", {}),
        "versions_changed": [
            f"session {i + 1}: {changed}"
            for i, session in enumerate(doc.get("sessions", []))
            # a session from before sessions kept theirs: nothing to compare
            if (changed := run_folder.changed_versions(doc, session.get("versions", {})))
        ],
        # the time the processes that wrote the run took, summed over its sessions
        "wall_s": wall,
        "trials_per_s": total / wall if wall > 0 else None,
    }


def _session_wall(con, sessions: list[dict[str, Any]]) -> float | None:
    """s: for each session (``run.toml``), from its start to the last batch written before the
    next session started."""
    if not sessions:
        return None
    starts = [dt.datetime.fromisoformat(s["started"]) for s in sessions]
    wall = 0.0
    for start, end in zip(starts, [*starts[1:], None], strict=True):
        (last,) = con.execute(
            f"SELECT max(created_at) FROM experiences WHERE {LEARNED_SQL} AND created_at >= ? "
            "AND (? IS NULL OR created_at < ?)",
            [start, end, end],
        ).fetchone()
        if last is not None:
            wall += (last - start).total_seconds()
    return wall


def _lacking(run_dir: Path, name: str) -> list[str]:
    """What keeps skill ``name`` from running: the skills it needs that have no verified range,
    those it needs only one of as one item ("hop-flip or hop-roll": acrobatics chains either;
    a run with hop and flip verified names those two only)."""
    if name not in SKILLS:
        return []
    skill = SKILLS[name]
    needs = skill.lacking(lambda n: _verified(run_dir, n))
    every = [n for n in needs if n not in skill.needs_any]
    either = [n for n in needs if n in skill.needs_any]
    return every + ([" or ".join(either)] if either else [])


def _verified(run_dir: Path, name: str) -> bool:
    """Whether the run has a ``name`` model with a verified range."""
    try:
        return skill_model.load(run_dir, name).verified is not None
    except skill_model.NoModel:
        return False


def status_of(model: skill_model.Model) -> str:
    """A learned model's status: "learned" where it verified a range (acrobatics: an empty
    one, with its chains' reliability), else "no reliable range"."""
    return "learned" if model.verified is not None else "no reliable range"


def no_success(trials: int, outside: int = 0) -> str:
    """The status of a skill none of whose ``trials`` succeeded inside explore's grid, where
    ``outside`` did outside it: "no success in 1333 trials: nothing to learn from"."""
    if not outside:
        return f"no success in {trials} trials: nothing to learn from"
    return (
        f"no success inside the searched grid in {trials} trials ({outside} outside it): "
        f"nothing to learn from"
    )


def _successes_in_grid(con, name: str) -> int:
    """How many of skill ``name``'s successes lie inside its explore grid (all of them for a
    skill without a grid, or one the log does not know)."""
    grid = SKILLS[name].explore_grid if name in SKILLS else {}
    inside = " AND ".join(f"{p} >= {lo} AND {p} < {hi}" for p, (lo, hi, _) in grid.items())
    (n,) = con.execute(
        f"SELECT count(*) FROM experiences WHERE skill = ? AND success AND ({inside or 'true'})",
        [name],
    ).fetchone()
    return int(n)


def paper_range(name: str) -> dict[str, list[float]]:
    """The paper's range of each of skill ``name``'s parameters, in their units; {} for none."""
    return {k: list(v) for k, v in SKILLS[name].paper_range.items()} if name in SKILLS else {}


def format_table(doc: dict[str, Any]) -> str:
    """The report as a table, one skill a row; columns as wide as their widest entry."""
    head = (
        f"run {doc['run']}: body {doc['morphology']}, seed {doc['seed']}, "
        f"{doc['trials']}/{doc['budget']} trials, {doc['sim_time']:.0f} s simulated"
        + (
            f", {doc['wall_s']:.0f} s wall, {doc['trials_per_s']:.1f} trials/s"
            if doc["trials_per_s"]
            else ""
        )
    )
    rows = [("skill", "trials", "ok", "phases", "verified range", "paper", "reliability", "robust")]
    for name, s in doc["skills"].items():
        phases = " ".join(f"{k} {v}" for k, v in s["trials"].items()) or s.get("status", "")
        rows.append(
            (
                name,
                str(s["total"]),
                str(s["successes"]),
                phases,
                range_text(s.get("range"))
                + performed_text(s)
                + follows_text(s.get("follows"))
                + _why_none(s),
                range_text(s.get("paper")),
                reliability_text(s),
                share_text(s.get("robust_reliability")),
            )
        )
    lines = [head, *aligned(rows, right={1, 2, 6, 7})]  # numbers align right
    lines.append(
        "reliability: requests in range from the start each skill was learned in; robust: "
        f"{robust.REQUESTS} random requests in range from real starts (hops from rest at "
        "another speed, or a stand before a flip)"
    )
    trav = doc.get("traversals") or {}
    if trav.get("total"):
        lines.append(f"traversals: {trav['total']}, {trav['crossed']} crossed (skill '{TRAVERSE}')")
    performs = doc.get("performs") or {}
    if performs.get("total"):
        lines.append(
            f"performs: {performs['total']}, {performs['succeeded']} succeeded (skill '{PERFORM}')"
        )
    v = doc.get("versions") or {}
    if v:
        lines.append("versions: " + ", ".join(f"{k} {v[k]}" for k in run_folder.SHAPING if k in v))
    lines += [f"  later with other versions, {c}" for c in doc.get("versions_changed", [])]
    return "\n".join(lines)


def performed_text(s: dict[str, Any]) -> str:
    """Where a hop's range is its performs' ("; its actions 0.05–1.32"), "" where not."""
    if "range" not in (s.get("performed") or {}):
        return ""
    ((lo, hi),) = s["verified"].values()
    return f"; its actions {lo:.2f}–{hi:.2f}"


def reliability_text(s: dict[str, Any]) -> str:
    """A skill entry's reliability as a percentage ("98 %"), "-" where it has none."""
    return share_text(s.get("reliability"))


def share_text(share: float | None) -> str:
    """A share as a percentage ("98 %"), "-" for None."""
    return "-" if share is None else f"{100 * share:.0f} %"


def aligned(rows: list[tuple[str, ...]], right: set[int]) -> list[str]:
    """``rows`` as lines of columns as wide as their widest cell, two spaces apart; the columns
    numbered in ``right`` aligned right."""
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
    return [
        "  ".join(
            c.rjust(w) if i in right else c.ljust(w)
            for i, (c, w) in enumerate(zip(r, widths, strict=True))
        ).rstrip()
        for r in rows
    ]


def _why_none(s: dict[str, Any]) -> str:
    """The status, in brackets, after the range of a tried skill that has none: " (no success
    in 1333 trials: nothing to learn from)"."""
    status = s.get("status", "learned")
    return f" ({status})" if s["total"] and not s.get("range") and status != "learned" else ""


def follows_text(follows: dict[str, list[float] | None] | None) -> str:
    """``"; height follows (1.20–1.62)"``: the free parameters, with what they came to."""
    if not follows:
        return ""
    return "; " + ", ".join(
        f"{k} follows" + (f" ({v[0]:.2f}–{v[1]:.2f})" if v else "") for k, v in follows.items()
    )


def range_text(r: dict[str, list[float]] | None) -> str:
    if not r:
        return "none"
    return ", ".join(f"{k} {lo:.2f}–{hi:.2f}" for k, (lo, hi) in r.items())
