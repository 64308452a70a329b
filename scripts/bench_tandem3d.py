"""TANDEM3D's world written with PyBullet, as a user of the thesis's simulator would: the same ten
YCB objects (their V-HACD decompositions, the URDF's collision origin and scale), set upright
at a random place in 30 x 30 cm, a random yaw and a table height varied +-2 cm; a capsule finger
(1 cm radius, 8 cm long, its tip at the pose) moved +-1 cm along x, y, z or turned +-15 degrees
about its own axes. PyBullet has no shape casts, so a move is swept in 1 mm (or 1 degree)
substeps, each a resetBasePositionAndOrientation and a getClosestPoints, stopping at the first
touch (orthotact's sweep is exact: conservative advancement on parry3d distances). Each reading is
flipped with probability 0.001 and a contact blurred by 2 mm. Random actions on one core; prints
steps/s beside orthotact's (benches/tandem.rs), read from DIR/rust_tandem.json.

    python scripts/bench_tandem3d.py DIR [--steps 20000]
"""
import argparse
import importlib.metadata
import json
import math
import os
import random
import re
import time

import pybullet as p

OBJECTS = ["YcbMustardBottle", "YcbPowerDrill", "YcbBanana", "YcbChipsCan", "YcbCrackerBox",
           "YcbHammer", "YcbMediumClamp", "YcbPear", "YcbStrawberry", "YcbTomatoSoupCan"]
RADIUS, LENGTH, STEP, TURN = 0.01, 0.08, 0.01, math.radians(15)
AREA, TABLE, REACH, TOP = 0.15, 0.02, 0.25, 0.40
FLIP, BLUR, TOUCH, MAX_ACTIONS = 0.001, 0.002, 0.0005, 2000


def asset(name, file):
    here = os.path.dirname(os.path.abspath(__file__))
    return os.path.join(here, "..", "assets", "ycb-objects", name, file)


def collision_origin(name):
    text = open(asset(name, "model.urdf")).read()
    block = text[text.index("<collision"):text.index("</collision>")]

    def three(tag, attr, default):
        m = re.search(r"<%s[^>]*\s%s=\"([^\"]*)\"" % (tag, attr), block)
        return [float(x) for x in m.group(1).split()] if m else default

    return three("origin", "xyz", [0, 0, 0]), three("origin", "rpy", [0, 0, 0]), three("mesh", "scale", [1, 1, 1])


def quat_mul(a, b):
    return p.multiplyTransforms([0, 0, 0], a, [0, 0, 0], b)[1]


def axis_angle(axis, angle):
    return p.getQuaternionFromAxisAngle(axis, angle)


class World:
    def __init__(self, rng):
        self.rng = rng
        p.connect(p.DIRECT)
        finger_shape = p.createCollisionShape(p.GEOM_CAPSULE, radius=RADIUS, height=LENGTH,
                                              collisionFramePosition=[0, 0, LENGTH / 2])
        self.finger = p.createMultiBody(baseMass=0, baseCollisionShapeIndex=finger_shape, basePosition=[0, 0, 1])
        self.shapes, self.shift = [], []
        for name in OBJECTS:
            xyz, rpy, scale = collision_origin(name)
            shape = p.createCollisionShape(p.GEOM_MESH, fileName=asset(name, "collision_vhacd.obj"), meshScale=scale,
                                           collisionFramePosition=xyz,
                                           collisionFrameOrientation=p.getQuaternionFromEuler(rpy))
            body = p.createMultiBody(baseMass=0, baseCollisionShapeIndex=shape, basePosition=[0, 0, 0])
            lo, hi = p.getAABB(body)
            p.removeBody(body)
            self.shapes.append(shape)
            # Upright on the table, its footprint centred (as orthotact's objects).
            self.shift.append([-(lo[0] + hi[0]) / 2, -(lo[1] + hi[1]) / 2, -lo[2]])
        self.body = None

    def reset(self, k):
        if self.body is not None:
            p.removeBody(self.body)
        k %= len(OBJECTS)
        x, y = self.rng.uniform(-AREA, AREA), self.rng.uniform(-AREA, AREA)
        yaw = self.rng.uniform(0, 2 * math.pi)
        self.table = self.rng.uniform(-TABLE, TABLE)
        orientation = p.getQuaternionFromEuler([0, 0, yaw])
        shift = p.rotateVector(orientation, self.shift[k])
        self.body = p.createMultiBody(baseMass=0, baseCollisionShapeIndex=self.shapes[k],
                                      basePosition=[x + shift[0], y + shift[1], self.table + shift[2]],
                                      baseOrientation=orientation)
        angle = self.rng.uniform(0, 2 * math.pi)
        self.pos = [0.24 * math.cos(angle), 0.24 * math.sin(angle), self.table + self.rng.uniform(0.02, 0.08)]
        self.orn = [0, 0, 0, 1]
        self.actions = 0
        direction = [-self.pos[0] / 0.24 * STEP, -self.pos[1] / 0.24 * STEP, 0]
        for _ in range(24):
            if self.translate(direction) is not None:
                break

    def reachable(self, pos, orn):
        up = p.rotateVector(orn, [0, 0, 1])
        return (abs(pos[0]) <= REACH and abs(pos[1]) <= REACH and self.table + RADIUS + 0.002 <= pos[2] <= TOP
                and up[2] >= -1e-4)

    def touch(self, pos, orn):
        p.resetBasePositionAndOrientation(self.finger, pos, orn)
        points = p.getClosestPoints(self.finger, self.body, distance=TOUCH)
        return points[0] if points else None

    def sense(self, point):
        contact = point is not None
        if self.rng.random() < FLIP:
            contact = not contact
        if contact and point is not None:
            return [c + self.rng.gauss(0, BLUR) for c in point[6]], point[7]
        return None

    def translate(self, delta):
        target = [a + b for a, b in zip(self.pos, delta)]
        if not self.reachable(target, self.orn):
            return "wall"
        for s in range(1, 11):
            pos = [a + b * s / 10 for a, b in zip(self.pos, delta)]
            hit = self.touch(pos, self.orn)
            if hit is not None:
                self.pos = [a + b * (s - 1) / 10 for a, b in zip(self.pos, delta)]
                return self.sense(hit)
        self.pos = target
        return self.sense(None)

    def turn(self, axis, sign):
        world_axis = p.rotateVector(self.orn, axis)
        target = quat_mul(axis_angle(world_axis, sign * TURN), self.orn)
        if not self.reachable(self.pos, target):
            return "wall"
        for s in range(1, 16):
            orn = quat_mul(axis_angle(world_axis, sign * TURN * s / 15), self.orn)
            hit = self.touch(self.pos, orn)
            if hit is not None:
                self.orn = quat_mul(axis_angle(world_axis, sign * TURN * (s - 1) / 15), self.orn)
                return self.sense(hit)
        self.orn = target
        return self.sense(None)

    def step(self, action):
        self.actions += 1
        axis, sign = [[1, 0, 0], [0, 1, 0], [0, 0, 1]][(action % 6) // 2], 1 if action % 2 == 0 else -1
        if action < 6:
            return self.translate([a * sign * STEP for a in axis])
        return self.turn(axis, sign)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("dir")
    ap.add_argument("--steps", type=int, default=20_000)
    args = ap.parse_args()
    rng = random.Random(1)
    world = World(rng)
    world.reset(0)
    contacts = 0
    start = time.perf_counter()
    for k in range(args.steps):
        if world.actions >= MAX_ACTIONS:
            world.reset(k)
        reading = world.step(rng.randrange(12))
        contacts += reading not in (None, "wall")
    py_rate = args.steps / (time.perf_counter() - start)
    rust = json.load(open(os.path.join(args.dir, "rust_tandem.json")))
    print("| environment (one core, random actions, 0.1 % / 2 mm noise) | steps/s |")
    print("|---|---|")
    print(f"| orthotact tandem3d (parry3d, exact sweep) | {rust['tandem3d_steps_per_second']:,.0f} |")
    version = importlib.metadata.version("pybullet")
    print(f"| PyBullet {version} (getClosestPoints per 1 mm / 1 degree substep, V-HACD parts) | {py_rate:,.0f} |")
    print(f"\northotact is {rust['tandem3d_steps_per_second'] / py_rate:.1f}x PyBullet here "
          f"({contacts} contacts read in {args.steps} PyBullet steps).")


if __name__ == "__main__":
    main()
