"""``kinteach-cli info FILE [--json]``: what a bag, recording CSV, plan, motion or scene file holds."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from kinteach_gui.core.errors import InputError
from kinteach_gui.core.files import read_text_file
from kinteach_gui.core.yaml_files import MAX_YAML_BYTES, parse_yaml
from kinteach_gui.robot.scene import load_scene
from kinteach_gui.storage.demonstration import BAG_SUFFIXES, list_topics, load_demonstration
from kinteach_gui.storage.motion_file import load_motion
from kinteach_gui.storage.recording import JOINT_TOPIC, RecordingInfo
from kinteach_gui.storage.thesis_motion import is_thesis_motion, load_thesis_motion


def add_arguments(parser: argparse.ArgumentParser):
    parser.add_argument("file", type=Path, metavar="FILE", help="bag (.bag, .mcap, .db3 or bag folder), CSV, motion or scene YAML")
    parser.add_argument("--json", action="store_true", help="print the summary as JSON")
    return run


def describe_file(path: Path) -> dict[str, Any]:
    """A summary of any file KinTeach reads; raises `InputError` for what it cannot read."""
    if not path.exists():
        raise InputError(f"{path} does not exist")
    if path.is_dir() or path.suffix.lower() in BAG_SUFFIXES:
        return _bag(path)
    if path.suffix.lower() == ".csv":
        demo = load_demonstration(path)
        return {"type": "joint trajectory (CSV)", "path": str(path), "samples": len(demo.times),
                "duration_s": round(demo.duration, 6), "joints": list(demo.joint_names), "notes": list(demo.notes)}
    if path.suffix.lower() in (".yaml", ".yml"):
        text = read_text_file(path, "file", max_bytes=MAX_YAML_BYTES)
        if is_thesis_motion(text):
            motion = load_thesis_motion(path)
            return {"type": "thesis motion (ROS DMP)", **_motion(motion)}
        if "kinteach-motion" in text:
            return {"type": "motion", **_motion(load_motion(path))}
        data = parse_yaml(text, f"file {path}")
        if not (isinstance(data, dict) and {"table", "obstacles", "workspace"} & set(map(str, data))):
            raise InputError(f"{path}: not a file KinTeach reads; expected a motion (kind: kinteach-motion), a scene "
                             "(schema_version, table, obstacles) or a thesis motion file (a LearnDMPFromDemoResponse)")
        scene = load_scene(path)
        return {"type": "scene", "name": scene.name, "tool": scene.tool_name,
                "obstacles": [f"{s.name} ({s.type})" for s in scene.obstacles],
                "workspace": scene.workspace.type if scene.workspace else None}
    raise InputError(f"{path.name}: unknown kind of file; expected a bag (.bag, .mcap, .db3, folder), .csv or .yaml")


def _bag(path: Path) -> dict[str, Any]:
    topics = list_topics(path)
    out: dict[str, Any] = {"type": "bag", "path": str(path), "topics": {t: {"type": m, "messages": n} for t, (m, n) in topics.items()}}
    info = RecordingInfo.read(path) if path.is_dir() else None
    if info is not None:
        out["recording"] = {"robot": info.robot, "rate_hz": info.rate_hz, "scene": info.scene, "notes": info.notes, "started": info.started}
    if JOINT_TOPIC in topics:
        demo = load_demonstration(path)
        out |= {"samples": len(demo.times), "duration_s": round(demo.duration, 6), "period_ms": round(demo.period * 1000, 4),
                "joints": list(demo.joint_names), "notes": list(demo.notes)}
    return out


def _motion(motion) -> dict[str, Any]:
    return {"name": motion.name, "version": motion.version, "formulation": motion.formulation, "robot": motion.robot,
            "joints": list(motion.joint_names), "weights": list(motion.weights.shape), "duration_s": motion.duration,
            "source": motion.source_path, "created": motion.created} | ({
        "model": motion.parameters.get("model"), "demonstrations": [dict(d) for d in motion.demonstrations],
        "uncertain_parts": [dict(p) for p in motion.uncertain_parts]}
        if getattr(motion, "demonstrations", ()) or getattr(motion, "uncertain_parts", ()) else {})


def run(args: argparse.Namespace) -> int:
    summary = describe_file(args.file)
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        for key, value in summary.items():
            if key in ("demonstrations", "uncertain_parts"):
                print(f"{key}:" + ("" if value else " none"))
                for item in value:
                    print("  - " + ", ".join(f"{k} {v}" for k, v in item.items()))
            else:
                print(f"{key}: {value}")
    return 0
