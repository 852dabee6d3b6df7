"""Import the thesis's learned motions: ROS DMP (sniekum/dmp 0.4–0.5) responses pickled into YAML.

Those files name Python classes in tags (``!!python/object/new:dmp.msg._DMPData.DMPData``).
They are read with a loader that knows exactly these tags and turns them into plain data;
every other tag — ``!!python/object/apply:os.system`` included — is refused before anything
is constructed.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import yaml

from kinteach_gui.core.errors import InputError
from kinteach_gui.core.yaml_files import BoundedLoader, load_yaml
from kinteach_gui.storage.demonstration import file_sha256
from kinteach_gui.storage.motion_file import MotionFile, motion_from_dict

_RESPONSE = "tag:yaml.org,2002:python/object/new:dmp.srv._LearnDMPFromDemo.LearnDMPFromDemoResponse"
_DMP_DATA = "tag:yaml.org,2002:python/object/new:dmp.msg._DMPData.DMPData"
#: ROS DMP's defaults when the file does not say (the thesis planned with these).
PLAN_DT = 0.008
INTEGRATE_ITER = 1


class _ThesisLoader(BoundedLoader):
    """The bounded loader plus the three tags the thesis's files use; any other python tag is an error."""


def _tuple(loader: _ThesisLoader, node: yaml.Node) -> list:
    return loader.construct_sequence(node, deep=True)


def _unicode(loader: _ThesisLoader, node: yaml.Node) -> str:
    return loader.construct_scalar(node)


def _object_state(kind: str):
    def construct(loader: _ThesisLoader, node: yaml.Node) -> dict:
        if not isinstance(node, yaml.MappingNode):
            raise yaml.constructor.ConstructorError(None, None, f"{kind} is not a mapping", node.start_mark)
        mapping = loader.construct_mapping(node, deep=True)
        if set(mapping) - {"state"}:
            raise yaml.constructor.ConstructorError(None, None, f"{kind} has unexpected keys {sorted(mapping)}", node.start_mark)
        return {"__kind__": kind, "state": mapping.get("state")}

    return construct


_ThesisLoader.add_constructor("tag:yaml.org,2002:python/tuple", _tuple)
_ThesisLoader.add_constructor("tag:yaml.org,2002:python/unicode", _unicode)
_ThesisLoader.add_constructor(_RESPONSE, _object_state("LearnDMPFromDemoResponse"))
_ThesisLoader.add_constructor(_DMP_DATA, _object_state("DMPData"))


def is_thesis_motion(text: str) -> bool:
    return "dmp.srv._LearnDMPFromDemo.LearnDMPFromDemoResponse" in text[:4096]


def load_thesis_motion(path: str | Path) -> MotionFile:
    """A thesis ``*.bag.yaml`` as a ``rosdmp`` motion (robot unknown: the file does not say)."""
    path = Path(path)
    data = load_yaml(path, "thesis motion file", _ThesisLoader)
    try:
        return _convert(data, path)
    except (KeyError, IndexError, TypeError, ValueError) as exc:
        raise InputError(f"{path}: not a ROS DMP LearnDMPFromDemo response ({type(exc).__name__}: {exc}); "
                         "expected computed_dmp, initial_pose, final_pose and joints") from None


def _convert(data: Any, path: Path) -> MotionFile:
    response = data["computed_dmp"]
    if not isinstance(response, dict) or response.get("__kind__") != "LearnDMPFromDemoResponse":
        raise ValueError("computed_dmp is not a LearnDMPFromDemoResponse")
    dmp_list, tau = response["state"][0], float(response["state"][1])
    k_gains, d_gains, weights = [], [], []
    for entry in dmp_list:
        if not isinstance(entry, dict) or entry.get("__kind__") != "DMPData":
            raise ValueError("an entry of dmp_list is not DMPData")
        k_gain, d_gain, w = entry["state"][0], entry["state"][1], entry["state"][2]
        k_gains.append(float(k_gain))
        d_gains.append(float(d_gain))
        weights.append([float(v) for v in w])
    joints = [str(j) for j in data["joints"]]
    start = np.array([float(v) for v in data["initial_pose"]])
    goal = np.array([float(v) for v in data["final_pose"]])
    if not (len(joints) == len(start) == len(goal) == len(weights)):
        raise ValueError(f"{len(joints)} joints, {len(start)} start values, {len(goal)} goal values, {len(weights)} DMPs")
    name = str(data.get("name", path.stem)).removesuffix(".bag")
    weights_array = np.array(weights)
    if not np.all(np.isfinite(weights_array)) or not np.all(np.isfinite(start)) or not np.all(np.isfinite(goal)) or not tau > 0:
        raise ValueError("weights, poses and tau must be finite and tau positive")
    parameters = {"K": k_gains, "D": d_gains, "n_bases": int(weights_array.shape[1]), "dt": PLAN_DT,
                  "integrate_iter": INTEGRATE_ITER, "basis": "fourier"}
    motion = MotionFile(name=name, formulation="rosdmp", joint_names=tuple(joints), parameters=parameters,
                        weights=weights_array, start=start, goal=goal, duration=tau, robot=None,
                        source_path=str(data.get("name", "")), source_sha256=file_sha256(path),
                        notes=f"imported from the thesis motion file {path.name}; demo duration {data.get('duration')} s")
    try:  # what is imported must be a motion file KinTeach reads back: the same checks
        return motion_from_dict(yaml.safe_load(motion.to_yaml()))
    except InputError as exc:
        raise ValueError(str(exc).removeprefix("motion file: ")) from None
