"""TANDEM's 2D identification world written with PyBullet, as the paper's code was: a cylinder
finger of 37.5 mm moved cell by cell (5 mm) over a 60 x 60 grid around one of the paper's
polygons (a concave triangle mesh, exact), contact read with getClosestPoints, each reading
flipped with probability 0.005. Random moves on one core; prints steps/s beside orthotact's
(benches/tandem.rs), read from DIR/rust_tandem.json.

    python scripts/bench_tandem.py DIR [--steps 200000]
"""
import argparse
import importlib.metadata
import json
import math
import os
import random
import time

import pybullet as p

GRID, CELL, RADIUS, NOISE = 60, 0.005, 0.0375 / 2, 0.005


def obj_path(k):
    here = os.path.dirname(os.path.abspath(__file__))
    return os.path.join(here, "..", "assets", "tandem-polygons", f"{k}.obj")


class World:
    def __init__(self, rng):
        self.rng = rng
        p.connect(p.DIRECT)
        self.finger = p.createMultiBody(
            baseMass=0,
            baseCollisionShapeIndex=p.createCollisionShape(p.GEOM_CYLINDER, radius=RADIUS, height=0.01),
            basePosition=[0, 0, 0.025],
        )
        self.objects = [
            p.createCollisionShape(p.GEOM_MESH, fileName=obj_path(k), flags=p.GEOM_FORCE_CONCAVE_TRIMESH)
            for k in range(10)
        ]
        self.body = None

    def reset(self, k):
        if self.body is not None:
            p.removeBody(self.body)
        angle = self.rng.uniform(0, 2 * math.pi)
        jitter = [self.rng.uniform(-0.005, 0.005), self.rng.uniform(-0.005, 0.005), 0]
        self.body = p.createMultiBody(
            baseMass=0,
            baseCollisionShapeIndex=self.objects[k % 10],
            basePosition=jitter,
            baseOrientation=p.getQuaternionFromEuler([0, 0, angle]),
        )
        self.cell = (self.rng.randrange(GRID), 0)
        self.actions = 0

    def centre(self, i, j):
        return [-GRID * CELL / 2 + (i + 0.5) * CELL, -GRID * CELL / 2 + (j + 0.5) * CELL, 0.025]

    def step(self, action):
        di, dj = [(0, 1), (1, 0), (0, -1), (-1, 0)][action]
        i, j = self.cell[0] + di, self.cell[1] + dj
        self.actions += 1
        if not (0 <= i < GRID and 0 <= j < GRID):
            return False
        p.resetBasePositionAndOrientation(self.finger, self.centre(i, j), [0, 0, 0, 1])
        contact = len(p.getClosestPoints(self.finger, self.body, distance=0.0)) > 0
        if self.rng.random() < NOISE:
            contact = not contact
        if not contact:
            self.cell = (i, j)
        return contact


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("dir")
    ap.add_argument("--steps", type=int, default=200_000)
    args = ap.parse_args()
    rng = random.Random(1)
    world = World(rng)
    world.reset(0)
    start = time.perf_counter()
    for k in range(args.steps):
        if world.actions >= 2000:
            world.reset(k)
        world.step(rng.randrange(4))
    py_rate = args.steps / (time.perf_counter() - start)
    rust = json.load(open(os.path.join(args.dir, "rust_tandem.json")))
    print("| environment (one core, random moves, 0.5 % noise) | steps/s |")
    print("|---|---|")
    print(f"| orthotact tandem2d (parry2d) | {rust['steps_per_second']:,.0f} |")
    version = importlib.metadata.version("pybullet")
    print(f"| PyBullet {version} (getClosestPoints, concave mesh) | {py_rate:,.0f} |")
    print(f"\northotact is {rust['steps_per_second'] / py_rate:.1f}x PyBullet here.")


if __name__ == "__main__":
    main()
