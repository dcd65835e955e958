#!/usr/bin/env python3
"""Replay N randomly picked trials of a run and count how many reproduce bit for bit: the check
to run after upgrading MuJoCo or editing a body file. Prints each difference found.

Example:
  .venv/bin/python scripts/replay_check.py runs/c1 --n 200
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from acrocur import replay
from acrocur.experience_log import connect


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("run", type=Path)
    p.add_argument("--n", type=int, default=200, help="trials to replay")
    p.add_argument("--seed", type=int, default=0, help="of the random pick")
    args = p.parse_args()
    con = connect(args.run)
    try:
        ids = [r[0] for r in con.execute("SELECT trial_id FROM experiences").fetchall()]
    finally:
        con.close()
    rng = np.random.default_rng(args.seed)
    picked = sorted(rng.choice(ids, size=min(args.n, len(ids)), replace=False).tolist())
    exact = 0
    for trial_id in picked:
        r = replay.replay(args.run, trial_id)
        if r.difference is None:
            exact += 1
        else:
            print(f"trial {trial_id}: {r.difference}")
    print(f"{exact}/{len(picked)} trials of {args.run} replay bit for bit")
    return 0 if exact == len(picked) else 1


if __name__ == "__main__":
    sys.exit(main())
