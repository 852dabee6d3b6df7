"""Import the thesis's learned motions: ROS DMP (sniekum/dmp 0.4–0.5) responses pickled into YAML.

Those files name Python classes in tags (``!!python/object/new:dmp.msg._DMPData.DMPData``).
They are read with a loader that knows exactly these tags and turns them into plain data;
every other tag — ``!!python/object/apply:os.system`` included — is refused before anything
is constructed.
"""

from __future__ import annotations

import math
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
    except InputError:
        raise
    except ValueError as exc:
        raise InputError(f"{path}: not a ROS DMP LearnDMPFromDemo response: {exc}; "
                         "expected computed_dmp, initial_pose, final_pose and joints") from None


def _item(container: Any, key: Any, where: str) -> Any:
    """``container[key]``, or a ValueError saying that ``where`` is missing."""
    try:
        return container[key]
    except (KeyError, IndexError, TypeError):
        raise ValueError(f"{where} is missing") from None


def _number(value: Any, where: str) -> float:
    try:
        return float(value)
    except (TypeError, ValueError, OverflowError):
        raise ValueError(f"{where} is not a number ({str(value)[:40]!r})") from None


def _numbers(values: Any, where: str) -> list[float]:
    if not isinstance(values, (list, tuple)):
        raise ValueError(f"{where} is not a list of numbers ({str(values)[:40]!r})")
    return [_number(v, f"{where}[{i}]") for i, v in enumerate(values)]


def _convert(data: Any, path: Path) -> MotionFile:
    if not isinstance(data, dict):
        raise ValueError("the file is not a mapping")
    response = _item(data, "computed_dmp", "computed_dmp")
    if not isinstance(response, dict) or response.get("__kind__") != "LearnDMPFromDemoResponse":
        raise ValueError("computed_dmp is not a LearnDMPFromDemoResponse")
    state = response.get("state")
    dmp_list = _item(state, 0, "computed_dmp's dmp_list")
    tau = _number(_item(state, 1, "computed_dmp's tau"), "computed_dmp's tau")
    if not isinstance(dmp_list, (list, tuple)) or not dmp_list:
        raise ValueError("computed_dmp's dmp_list is not a list of DMPData (one per joint)")
    k_gains, d_gains, weights = [], [], []
    for i, entry in enumerate(dmp_list):
        if not isinstance(entry, dict) or entry.get("__kind__") != "DMPData":
            raise ValueError(f"dmp_list[{i}] is not DMPData")
        where = f"dmp_list[{i}]"
        k_gains.append(_number(_item(entry.get("state"), 0, f"{where}'s k_gain"), f"{where}'s k_gain"))
        d_gains.append(_number(_item(entry.get("state"), 1, f"{where}'s d_gain"), f"{where}'s d_gain"))
        weights.append(_numbers(_item(entry.get("state"), 2, f"{where}'s weights"), f"{where}'s weights"))
    joints_value = _item(data, "joints", "joints")
    if not isinstance(joints_value, (list, tuple)):
        raise ValueError("joints is not a list of names")
    joints = [str(j) for j in joints_value]
    start = np.array(_numbers(_item(data, "initial_pose", "initial_pose"), "initial_pose"))
    goal = np.array(_numbers(_item(data, "final_pose", "final_pose"), "final_pose"))
    if not (len(joints) == len(start) == len(goal) == len(weights)):
        raise ValueError(f"{len(joints)} joints, {len(start)} start values, {len(goal)} goal values, {len(weights)} DMPs")
    name = str(data.get("name", path.stem)).removesuffix(".bag")
    if len({len(w) for w in weights}) > 1:
        raise ValueError(f"the DMPs have different numbers of weights ({sorted({len(w) for w in weights})})")
    weights_array = np.array(weights, dtype=float).reshape(len(weights), -1)
    for values, where in ((weights_array, "weights"), (start, "initial_pose"), (goal, "final_pose")):
        if not np.all(np.isfinite(values)):
            raise InputError(f"{path}: {where}: expected finite numbers, got {values[~np.isfinite(values)][0]}")
    if not (math.isfinite(tau) and tau > 0):
        raise InputError(f"{path}: tau: expected a positive number of seconds, got {tau}")
    parameters = {"K": k_gains, "D": d_gains, "n_bases": int(weights_array.shape[1]), "dt": PLAN_DT,
                  "integrate_iter": INTEGRATE_ITER, "basis": "fourier"}
    motion = MotionFile(name=name, formulation="rosdmp", joint_names=tuple(joints), parameters=parameters,
                        weights=weights_array, start=start, goal=goal, duration=tau, robot=None,
                        source_path=str(data.get("name", "")), source_sha256=file_sha256(path),
                        notes=f"imported from the thesis motion file {path.name}; demo duration {data.get('duration')} s")
    try:  # what is imported must be a motion file KinTeach reads back: the same checks
        return motion_from_dict(yaml.safe_load(motion.to_yaml()))
    except InputError as exc:
        problem = str(exc).removeprefix("motion file: ")
        for ours, theirs in _FIELDS.items():
            if problem.startswith(ours):
                problem = theirs + problem.removeprefix(ours)
                break
        raise InputError(f"{path}: {problem}") from None


# A motion file's fields as the thesis file names them, for messages about its values.
_FIELDS = {"parameters.K": "k_gain", "parameters.D": "d_gain", "duration": "tau", "joint_names": "joints",
           "start": "initial_pose", "goal": "final_pose", "parameters.n_bases": "the number of weights"}
