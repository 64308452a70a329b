#!/usr/bin/env python3
"""Writes small real-robot TANDEM trial logs in the layout the thesis's public code writes, for
orthotact's tests (tests/fixtures/real-trials/): one folder per trial with

  obs.npy      T x 1 x 60 x 60 uint8 grids: 0 contact, 255 free, 127 unexplored,
               63 finger on a contact pixel, 191 finger on a free pixel
  actions.npy  a pickled object array, one dict per step with the discriminator's probabilities
  stat.json    0_actions, 0_explored_pixels, 0_success, 0_gt, 0_prediction, as strings

The trajectories are made up (a finger sweeping towards a rectangle, marking what it felt); no
real log is in the repository. Needs numpy:

  python3 scripts/real_trial_fixture.py tests/fixtures/real-trials
"""

import json
import pathlib
import sys

import numpy as np

CONTACT, FINGER_ON_CONTACT, UNEXPLORED, FINGER_ON_FREE, FREE = 0, 63, 127, 191, 255
GRID = 60
OBJECTS = 10


def trial(seed, truth, prediction, success, steps):
    """A finger moving in +x from the left edge along row `y`, touching a block at column 8."""
    rng = np.random.default_rng(seed)
    y = int(rng.integers(20, 40))
    grid = np.full((GRID, GRID), UNEXPLORED, dtype=np.uint8)
    obs, actions = [], []
    x = 0
    for t in range(steps):
        grid[x, y] = FREE
        if x + 1 >= 8:
            # A contact: the cell ahead and its neighbours along the edge, finger stays.
            grid[8, y] = CONTACT
            y = min(GRID - 1, y + 1)
        else:
            x += 1
        frame = grid.copy()
        frame[x, y] = FINGER_ON_CONTACT if grid[x, y] == CONTACT else FINGER_ON_FREE
        obs.append(frame[None])
        probs = rng.dirichlet(np.ones(OBJECTS)).astype(np.float32)
        actions.append({"action": 1, "probs": probs})
    stat = {
        "0_actions": str(steps),
        "0_explored_pixels": str(int((grid != UNEXPLORED).sum())),
        "0_success": str(bool(success)),
        "0_gt": str(truth),
        "0_prediction": str(prediction),
    }
    return np.stack(obs).astype(np.uint8), np.array(actions, dtype=object), stat


def main():
    out = pathlib.Path(sys.argv[1] if len(sys.argv) > 1 else "tests/fixtures/real-trials")
    # Folder names as the logger numbers them; 10 sorts after 2.
    for name, (seed, truth, prediction, success, steps) in {
        "trial_0": (1, 3, 3, True, 12),
        "trial_2": (2, 7, 1, False, 14),
        "trial_10": (3, 0, 0, True, 13),
    }.items():
        d = out / name
        d.mkdir(parents=True, exist_ok=True)
        obs, actions, stat = trial(seed, truth, prediction, success, steps)
        np.save(d / "obs.npy", obs)
        np.save(d / "actions.npy", actions, allow_pickle=True)
        (d / "stat.json").write_text(json.dumps(stat, indent=2) + "\n")
    print(f"wrote 3 trials to {out}")


if __name__ == "__main__":
    main()
