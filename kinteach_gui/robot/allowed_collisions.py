"""Compute a robot's allowed-collision matrix: the link pairs the checker may skip.

``python -m kinteach_gui.robot.allowed_collisions ROBOT [--samples N] [--seed S]`` writes
``resources/robots/<id>/allowed_collisions.yaml``. A pair is allowed when

* the links are adjacent (a joint connects them: their hulls touch at the joint), or
* their hulls overlap in every sampled configuration (rigidly in contact), or
* the vendor's SRDF disables it **and** it never came closer than ``--srdf-gap`` in the
  samples (an SRDF pair that the samples show colliding stays checked), or
* it never came closer than ``--never-gap`` (default 5 cm) in N uniformly random
  configurations within the joint limits (default 20,000, seed 0).

Sampling cannot prove that a pair never touches; the gaps make a miss unlikely and the file
records, for every pair, the smallest distance seen so a reviewer can judge.
"""

from __future__ import annotations

import argparse
import sys
import xml.etree.ElementTree as ET

import numpy as np
import yaml

from kinteach_gui.robot.collision import CollisionWorld, allowed_pairs_file
from kinteach_gui.robot.kinematics import joint_frames
from kinteach_gui.robot.model import RobotModel, load_robot, robot_dir
from kinteach_gui.robot.scene import scene_from_dict
from kinteach_gui.robot.validation import _PairDistance


def adjacent_pairs(model: RobotModel) -> set[frozenset[str]]:
    link_of_joint = {b.joint: b.link for b in model.bodies}
    out = set()
    for j in range(model.dof):
        parent = model.parents[j]
        if j in link_of_joint and parent in link_of_joint:
            out.add(frozenset((link_of_joint[parent], link_of_joint[j])))
    return out


def srdf_pairs(robot_id: str) -> set[frozenset[str]]:
    path = robot_dir(robot_id) / f"{robot_id}.srdf"
    if not path.exists():
        return set()
    return {frozenset((e.get("link1"), e.get("link2"))) for e in ET.parse(path).getroot().iter("disable_collisions")}


def sampled_min_distances(model: RobotModel, samples: int, seed: int) -> dict[frozenset[str], tuple[float, float]]:
    """For every link pair on different joints: (min distance, max distance) over random configurations."""
    bare = scene_from_dict({"schema_version": 1, "table": {"size": [0.1, 0.1], "top": -10.0}})
    world = CollisionWorld(model, bare, allowed=set())
    pairs = [p for p in world.pairs if p.a.kind == "link" and p.b.kind == "link"]
    solvers = [_PairDistance(p) for p in pairs]
    rng = np.random.default_rng(seed)
    q = rng.uniform(*model.sampling_bounds(), size=(samples, model.dof))
    rotation, position = joint_frames(model, q)
    # A link may be several convex pieces: a link pair's distance in a configuration is its pieces' closest.
    keys = sorted({frozenset(p.names) for p in pairs}, key=sorted)
    index = {key: k for k, key in enumerate(keys)}
    of_pair = [index[frozenset(p.names)] for p in pairs]
    low = np.full(len(keys), np.inf)
    high = np.full(len(keys), -np.inf)
    for i in range(samples):
        here = np.full(len(keys), np.inf)
        for k, solve in zip(of_pair, solvers, strict=True):
            d, _ = solve(world.object_pose(solve.pair.a, rotation, position, i), world.object_pose(solve.pair.b, rotation, position, i))
            here[k] = min(here[k], d)
        np.minimum(low, here, out=low)
        np.maximum(high, here, out=high)
    return {key: (float(lo), float(hi)) for key, lo, hi in zip(keys, low, high, strict=True)}


def compute(robot_id: str, samples: int, seed: int, never_gap: float, srdf_gap: float) -> dict:
    model = load_robot(robot_id)
    adjacent = adjacent_pairs(model)
    vendor = srdf_pairs(robot_id)
    seen = sampled_min_distances(model, samples, seed)
    allowed, checked = [], []
    for pair in sorted(set(seen) | adjacent, key=sorted):
        low, high = seen.get(pair, (float("nan"), float("nan")))
        entry = {"links": sorted(pair), "min_distance_m": round(low, 4)}
        if pair in adjacent:
            allowed.append(entry | {"reason": "adjacent"})
        elif high <= 0:
            allowed.append(entry | {"reason": "always in contact"})
        elif pair in vendor and low > srdf_gap:
            allowed.append(entry | {"reason": "srdf"})
        elif low > never_gap:
            allowed.append(entry | {"reason": f"never closer than {never_gap} m in {samples} samples"})
        else:
            checked.append(entry | ({"note": "disabled by the SRDF, but collided in sampling"} if pair in vendor else {}))
    return {
        "robot": robot_id,
        "generated_by": f"python -m kinteach_gui.robot.allowed_collisions {robot_id} --samples {samples} --seed {seed}",
        "method": {"samples": samples, "seed": seed, "never_gap_m": never_gap, "srdf_gap_m": srdf_gap,
                   "distribution": "uniform within the joint position limits"},
        "allowed": allowed,
        "checked": checked,
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m kinteach_gui.robot.allowed_collisions", description=__doc__.splitlines()[0])
    parser.add_argument("robots", nargs="+")
    parser.add_argument("--samples", type=int, default=20_000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--never-gap", type=float, default=0.05)
    parser.add_argument("--srdf-gap", type=float, default=0.0)
    args = parser.parse_args(argv)
    for robot_id in args.robots:
        result = compute(robot_id, args.samples, args.seed, args.never_gap, args.srdf_gap)
        path = allowed_pairs_file(robot_id)
        header = "# Link pairs the collision checker skips, and why. Generated; do not edit by hand.\n"
        path.write_text(header + yaml.safe_dump(result, sort_keys=False, width=120), encoding="utf-8")
        print(f"{path}: {len(result['allowed'])} allowed, {len(result['checked'])} checked")
    return 0


if __name__ == "__main__":
    sys.exit(main())
