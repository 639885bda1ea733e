#!/usr/bin/env python3
"""OpenSim's own kinematics and muscle geometry of a model at sampled poses.

Writes the fixture the import's comparison test reads
(import/tests/opensim_reference.rs): for POSES poses drawn uniformly over
the ranges of the model's unlocked coordinates (a seeded generator; the
coordinates of the joints of the kept bodies only), OpenSim's

  - origin and orientation in ground of every kept body
    (`Body.getTransformInGround`: p and R, row-major),
  - length of every kept muscle (`Muscle.getLength`),
  - moment arm of every kept muscle about every sampled coordinate
    (`Muscle.computeMomentArm`), stored where it is not zero at every pose.

The selection follows `hilc import --side`: `--side r` leaves out bodies and
muscles whose names end in `_l`.

    pip install -r tools/requirements.txt
    python3 tools/opensim_reference.py import/tests/data/gait2392_thelen2003muscle.osim \
        --side r --poses 200 --seed 2392 --out import/tests/data/gait2392_opensim_reference.json
"""

import argparse
import json
import math
import random
import sys

import opensim as osim


def keeps(side, name):
    return side is None or not name.endswith("_l" if side == "r" else "_r")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("model")
    ap.add_argument("--out", required=True)
    ap.add_argument("--side", choices=["r", "l"])
    ap.add_argument("--poses", type=int, default=200)
    ap.add_argument("--seed", type=int, default=2392)
    args = ap.parse_args()

    osim.Logger.setLevelString("error")
    model = osim.Model(args.model)
    state = model.initSystem()

    bodies = [b for b in model.getBodySet() if keeps(args.side, b.getName())]
    kept = {b.getName() for b in bodies}
    coords = []
    for j in model.getJointSet():
        if j.getChildFrame().findBaseFrame().getName() not in kept:
            continue
        for i in range(j.numCoordinates()):
            c = j.get_coordinates(i)
            if not c.getDefaultLocked():
                coords.append(c)
    muscles = [m for m in model.getMuscles() if keeps(args.side, m.getName())]

    rng = random.Random(args.seed)
    poses = []
    body_rows = {b.getName(): [] for b in bodies}
    lengths = {m.getName(): [] for m in muscles}
    arms = {m.getName(): {c.getName(): [] for c in coords} for m in muscles}
    for _ in range(args.poses):
        q = [rng.uniform(c.getRangeMin(), c.getRangeMax()) for c in coords]
        for c, v in zip(coords, q):
            c.setValue(state, v, False)
        model.realizePosition(state)
        poses.append(q)
        for b in bodies:
            t = b.getTransformInGround(state)
            p, r = t.p(), t.R()
            body_rows[b.getName()].append(
                [p.get(i) for i in range(3)] + [r.get(i, k) for i in range(3) for k in range(3)]
            )
        for m in muscles:
            lengths[m.getName()].append(m.getLength(state))
            for c in coords:
                arms[m.getName()][c.getName()].append(m.computeMomentArm(state, c))

    # OpenSim's moment arm is −∂L/∂q: check its sign on one pose by a
    # central difference before trusting the fixture.
    m, c = muscles[0], max(coords, key=lambda c: max(abs(a) for a in arms[muscles[0].getName()][c.getName()]))
    for cc, v in zip(coords, poses[0]):
        cc.setValue(state, v, False)
    h, v = 1e-6, c.getValue(state)
    c.setValue(state, v + h, False)
    model.realizePosition(state)
    up = m.getLength(state)
    c.setValue(state, v - h, False)
    model.realizePosition(state)
    down = m.getLength(state)
    fd = -(up - down) / (2 * h)
    if abs(fd - arms[m.getName()][c.getName()][0]) > 1e-6:
        sys.exit(f"moment arm of {m.getName()} about {c.getName()}: {arms[m.getName()][c.getName()][0]} is not -dL/dq = {fd}")

    def g(v, digits):
        return float(f"{v:.{digits}g}")

    out = {
        "produced_by": "tools/opensim_reference.py " + " ".join(sys.argv[1:]),
        "opensim_version": osim.__version__,
        "model": model.getName(),
        "seed": args.seed,
        "side": args.side,
        "coordinates": [c.getName() for c in coords],
        "poses": [[g(v, 17) for v in q] for q in poses],
        "bodies": {
            name: [[g(v, 15) for v in row] for row in rows] for name, rows in body_rows.items()
        },
        "muscles": {
            name: {
                "length": [g(v, 12) for v in lengths[name]],
                "moment_arms": {
                    c: [g(v, 12) for v in a]
                    for c, a in arms[name].items()
                    if any(abs(x) > 1e-12 for x in a)
                },
            }
            for name in lengths
        },
    }
    with open(args.out, "w") as f:
        json.dump(out, f, separators=(",", ":"))
        f.write("\n")
    print(f"{args.out}: {len(poses)} poses, {len(bodies)} bodies, {len(muscles)} muscles, {len(coords)} coordinates")


if __name__ == "__main__":
    main()
