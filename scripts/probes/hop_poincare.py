#!/usr/bin/env python3
"""How stable a run's hop gaits are, and whether feedback lets them change speed.

For each gait of the run's hop model (every 0.1 m/s over its verified range) it hops 30 times
from rest, takes the last landing as the gait's fixed point, and linearises the one-hop
Poincaré map, landing state → next landing state, by central differences:

    e' − e* ≈ A (e − e*) + B (p − p*)

with e the landing state (leg pitch, hip angle, forward and vertical speed, pitch and hip
rates) and p the action's parameters (the two timed pieces' durations, every piece's target
angle and log-stiffness). It prints the largest |eigenvalues| of A (below 1: the gait is
locally stable) and of A − BK, K the discrete LQR gain; then speed changes from steady hops,
with the action switched at once (open loop) and with a ramp of
0.1 m/s per hop in which each hop's action is corrected by its gait's K from the landing state.
A diagnostic (docs/decisions.md, "Recovery"); the curriculum's gait library
(acrocur/gait_search.py) is built from the same linearisation.

Example:
  .venv/bin/python scripts/probes/hop_poincare.py runs/c1
  .venv/bin/python scripts/probes/hop_poincare.py runs/c1 --switch 1.0:0.5 --switch 1.5:1.0
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np

from acrocur import learning, skill_model
from acrocur.experience_log import as_dicts, connect, landing_state
from acrocur.gait_search import SETTLE_HOPS, GaitFinder
from acrocur.gaits import action, landing_vector
from acrocur.simulator import Simulator


class Gaits(GaitFinder):
    """The run's learned gaits, linearised on demand, with speed changes between them."""

    def __init__(self, sim: Simulator, hop):
        super().__init__(sim, hop)
        self.lqr: dict[float, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}

    def linearise_gait(self, v: float):
        got = self.learned(v)
        if got is None:
            return None
        base, e0, p0, residual = got
        A, B, K = self.linearise(base, e0, p0)
        self.lqr[v] = (e0, p0, K)
        return residual, A, B, K

    def nearest(self, v: float) -> float:
        return min(self.lqr, key=lambda u: abs(u - v))

    def switch(self, v0: float, v1: float, *, feedback: bool, hops: int = 40) -> str:
        base = self.steady(v0)
        if base is None:  # its own hop from rest falls, or never settles
            return f"no steady hop at {v0:.1f} m/s"
        ep = self.ramp(base, v1, feedback=feedback, hops=hops, start=v0)
        if not ep.completed:
            return f"falls at hop {len(ep.landings) + 1}"
        L = ep.landings
        speed = (L[-1].state.com_x - L[-11].state.com_x) / (L[-1].state.time - L[-11].state.time)
        return f"{hops} hops, ends at {speed:.2f} m/s"

    def ramp(self, base, v1: float, *, feedback: bool, hops: int, start: float):
        """From landing state ``base``: hops toward ``v1``, from the gait nearest ``start``."""
        self.sim.reset(np.array(base.qpos), np.array(base.qvel))
        state = {"v": self.nearest(start) if feedback else v1}

        def control(L, k):
            if k >= hops:
                return None
            if not feedback:
                return self.hop.action_for(v1)
            step = max(-0.1, min(0.1, v1 - state["v"]))
            state["v"] = self.nearest(state["v"] + step)
            e0, p0, K = self.lqr[state["v"]]
            e = landing_vector(L.state if L is not None else base)
            return action(p0 - K @ (e - e0))

        return self.sim.run(control)


def main() -> None:
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("run", type=Path)
    ap.add_argument("--switch", action="append", help="FROM:TO speeds, m/s (repeatable)")
    ap.add_argument(
        "--flips", type=int, default=60, help="Flip landings from the log to recover from."
    )
    args = ap.parse_args()
    doc, morph = learning.open_run(args.run)
    hop = skill_model.load(args.run, "hop")
    gaits = Gaits(Simulator(morph, timestep=doc["timestep"]), hop)
    lo, hi = hop.verified
    print("gait m/s  fixed-point residual  |eig A| (open loop)  |eig A-BK| (LQR)")
    for v in np.round(np.arange(math.ceil(lo * 10) / 10, hi, 0.1), 2):
        try:
            got = gaits.linearise_gait(float(v))
        except ArithmeticError as e:
            print(f"{v:8.2f}  {e}")
            continue
        if got is None:
            print(f"{v:8.2f}  falls within {SETTLE_HOPS} hops from rest")
            continue
        residual, A, B, K = got
        top = lambda M: " ".join(f"{x:.2f}" for x in sorted(np.abs(np.linalg.eigvals(M)))[::-1][:3])  # noqa: E731
        print(f"{v:8.2f}  {residual:20.4f}  {top(A):>19}  {top(A - B @ K):>16}")
    pairs = args.switch or ["1.0:0.8", "1.0:0.5", "1.5:1.0", "1.8:1.0", "0.5:1.5"]
    print("\nspeed change      open loop (switch at once)   LQR ramp 0.1 m/s per hop")
    for pair in pairs:
        v0, v1 = (float(x) for x in pair.split(":"))
        print(
            f"{v0:.1f} -> {v1:.1f} m/s  {gaits.switch(v0, v1, feedback=False):>27}   "
            f"{gaits.switch(v0, v1, feedback=True)}"
        )
    landings = flip_landings(args.run, args.flips)
    if landings:
        print(f"\n{len(landings)} successful flips' landings, hopped on for 20 hops toward 1.0 m/s")
        for feedback in (False, True):
            hops = sorted(
                min(
                    len(gaits.ramp(s, 1.0, feedback=feedback, hops=20, start=s.com_vx).landings), 20
                )
                for s in landings
            )
            label = "LQR ramp from the fastest gait" if feedback else "open loop, 1.0 m/s gait"
            print(f"  {label}: hops stood, median {hops[len(hops) // 2]}, most {hops[-1]}")


def flip_landings(run: Path, n: int):
    con = connect(run)
    try:
        rows = as_dicts(
            con.execute(
                "SELECT l.* FROM landings l JOIN experiences e USING (trial_id) "
                "WHERE e.skill = 'flip' AND e.success AND l.landing = 1 "
                "ORDER BY hash(l.trial_id) LIMIT ?",
                [n],
            )
        )
    finally:
        con.close()
    return [landing_state(r) for r in rows]


if __name__ == "__main__":
    main()
