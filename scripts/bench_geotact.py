"""GEOTACT's granular bed written with PyBullet, as a user without a GPU would write it: the same
square bin (40 x 40 cm), the same grains (glass, 2500 kg/m3, friction 0.5) poured on the same
lattice and settled 1.5 s, the same step (1/60 s, 4 solver iterations), and the same drag of the
open gripper (two capsule fingers of 1 cm radius, 143 mm apart, moved 1 cm per 0.1 s: 12 cm across
the closing axis, then 12 cm along it). PyBullet has no kinematic bodies: the fingers are massless
bodies placed every step (resetBasePositionAndOrientation), as its examples do. Prints the
simulated seconds per wall-clock second beside orthotact's (benches/geotact.rs, read from
DIR/rust_geotact.json) and the largest finger force (summed normal forces).

    python scripts/bench_geotact.py DIR [--beds cpu,paper]
"""
import argparse
import importlib.metadata
import json
import math
import os
import time

import pybullet as p

BEDS = {"cpu": (0.010, 1372), "paper": (0.007, 4000)}
BIN, DT, ITERS, DENSITY, FRICTION = 0.2, 1.0 / 60.0, 4, 2500.0, 0.5
SPAN, FINGER_R, FINGER_LEN, CLEARANCE, MOVE_S = 0.143, 0.01, 0.12, 0.005, 0.1


def pour(radius, count):
    pitch = 2.0 * radius * 1.08
    per_row = max(1, int(math.floor((2 * BIN - 2 * radius) / pitch)))
    start = -BIN + radius + 0.5 * (2 * BIN - 2 * radius - (per_row - 1) * pitch)
    out = []
    for k in range(count):
        layer, i, j = k // (per_row * per_row), (k // per_row) % per_row, k % per_row
        out.append([start + i * pitch, start + j * pitch, radius * 1.05 + layer * pitch])
    return out


def bed(radius, count):
    p.resetSimulation()
    p.setGravity(0, 0, -9.81)
    p.setPhysicsEngineParameter(fixedTimeStep=DT, numSolverIterations=ITERS)
    t, wall = 0.05, 0.25
    for centre, half in [((0, 0, -t), (BIN + t, BIN + t, t)),
                         ((BIN + t, 0, wall / 2), (t, BIN + t, wall / 2)), ((-BIN - t, 0, wall / 2), (t, BIN + t, wall / 2)),
                         ((0, BIN + t, wall / 2), (BIN + t, t, wall / 2)), ((0, -BIN - t, wall / 2), (BIN + t, t, wall / 2))]:
        box = p.createCollisionShape(p.GEOM_BOX, halfExtents=half)
        body = p.createMultiBody(0, box, basePosition=centre)
        p.changeDynamics(body, -1, lateralFriction=FRICTION)
    sphere = p.createCollisionShape(p.GEOM_SPHERE, radius=radius)
    mass = DENSITY * 4.0 / 3.0 * math.pi * radius ** 3
    positions = pour(radius, count)
    grains = []
    for k in range(0, len(positions), 512):
        ids = p.createMultiBody(mass, sphere, batchPositions=positions[k:k + 512])
        grains.extend(ids if isinstance(ids, (list, tuple)) else [ids])
    for g in grains:
        p.changeDynamics(g, -1, lateralFriction=FRICTION, linearDamping=0.5, angularDamping=0.5)
    t0 = time.perf_counter()
    for _ in range(int(round(1.5 / DT))):
        p.stepSimulation()
    settle_s = time.perf_counter() - t0
    capsule = p.createCollisionShape(p.GEOM_CAPSULE, radius=FINGER_R, height=FINGER_LEN)
    fingers = [p.createMultiBody(0, capsule, basePosition=[0, 0, 1]) for _ in range(2)]
    return fingers, settle_s


def place(fingers, x, y, theta):
    z = CLEARANCE + FINGER_R + FINGER_LEN / 2
    for k, f in enumerate(fingers):
        s = 0.5 * SPAN if k == 0 else -0.5 * SPAN
        p.resetBasePositionAndOrientation(f, [x + s * math.cos(theta), y + s * math.sin(theta), z], [0, 0, 0, 1])


def drag(fingers):
    x, y = -0.09, -0.08
    place(fingers, x, y, 0.0)
    for _ in range(6):
        p.stepSimulation()
    n = int(round(MOVE_S / DT))
    forces = []
    t0 = time.perf_counter()
    sim = 0.0
    for dx, dy in [(0, 1)] * 12 + [(1, 0)] * 12:
        sums = [0.0, 0.0]
        for i in range(1, n + 1):
            place(fingers, x + dx * 0.01 * i / n, y + dy * 0.01 * i / n, 0.0)
            p.stepSimulation()
            sim += DT
            if 2 * i > n:
                for k, f in enumerate(fingers):
                    sums[k] += sum(c[9] for c in p.getContactPoints(bodyA=f))
        x, y = x + dx * 0.01, y + dy * 0.01
        forces.extend(s / (n - n // 2) for s in sums)
    return sim / (time.perf_counter() - t0), max(forces)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("dir")
    ap.add_argument("--beds", default="cpu,paper")
    args = ap.parse_args()
    rust = {}
    try:
        rust = {r["bed"]: r for r in json.load(open(os.path.join(args.dir, "rust_geotact.json")))}
    except OSError:
        pass
    p.connect(p.DIRECT)
    version = importlib.metadata.version("pybullet")
    print("| bed | grains | orthotact (rapier3d), x real time | PyBullet %s, x real time | ratio | drag max, orthotact | drag max, PyBullet |" % version)
    print("|---|---|---|---|---|---|---|")
    for name in args.beds.split(","):
        radius, count = BEDS[name]
        fingers, settle_s = bed(radius, count)
        speed, force = drag(fingers)
        r = rust.get(name, {})
        ours = r.get("real_time", float("nan"))
        print("| %s | %d x %.0f mm | %.2f | %.2f | %.1f | %.2f N | %.2f N |" % (
            name, count, radius * 2000, ours, speed, ours / speed, r.get("drag_max_n", float("nan")), force))


if __name__ == "__main__":
    main()
