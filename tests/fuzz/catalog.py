"""Every hostile-input case: what the file is, which commands read it, and the right answer.

One table for three uses: ``make_corpus.py`` writes the static files under ``corpus/`` (and
their README) from it, the generated cases (bags, files over 50 KB, FIFOs) are built from it
at test time, and ``test_hostile_input.py`` turns it into CLI invocations and judges them.

The right answer of a case is a set of exit codes per command (docs/command-line.md): 2, bad
input, unless the entry says otherwise. Where a file is actually valid, or where accepting
it is as right as refusing it, the entry lists 0 (or 1 for ``check``) explicitly.
"""

from __future__ import annotations

import json
import os
import random
import re
import shutil
import sqlite3
import struct
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import yaml

HERE = Path(__file__).resolve().parent
CORPUS = HERE / "corpus"

UR = ("shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint", "wrist_1_joint", "wrist_2_joint", "wrist_3_joint")
HOME = (0.0, -1.5708, 1.5708, -1.5708, -1.5708, 0.0)

#: Commands that read each kind of file.
COMMANDS: dict[str, tuple[str, ...]] = {
    "motion": ("info", "plan"),
    "scene": ("info", "check-scene"),
    "thesis": ("info", "import"),
    "recording_sidecar": ("info", "import", "learn"),
    "csv": ("info", "import", "learn", "check"),
    "bag": ("info", "import", "learn"),
    "names": ("import-rec-ws", "import-motion-ws", "learn-out", "import-out"),
}

Expect = dict[str, frozenset[int]]


def expect(default: tuple[int, ...] = (2,), **per_command: tuple[int, ...] | int) -> Expect:
    """Allowed exit codes per command; ``check_scene`` stands for ``check-scene``."""
    out = {"*": frozenset(default)}
    for command, codes in per_command.items():
        out[command.rstrip("_").replace("_", "-")] = frozenset((codes,) if isinstance(codes, int) else codes)
    return out


BAD = expect()


@dataclass(frozen=True)
class Entry:
    """One hostile input.

    ``content`` makes a static corpus file (bytes or text, < 50 KB); ``generate(folder)``
    builds a test-time one in ``folder`` and returns its path (bags, big files, FIFOs).
    ``mention`` is a regex a refusal message must match (beyond naming the file).
    """

    kind: str
    name: str
    about: str
    answer: str
    expected: Expect = field(default_factory=lambda: BAD)
    content: Callable[[], bytes | str] | None = None
    generate: Callable[[Path], Path] | None = None
    mention: str | None = None

    @property
    def static(self) -> bool:
        return self.content is not None

    def allowed(self, command: str) -> frozenset[int]:
        return self.expected.get(command, self.expected["*"])


# ----------------------------------------------------------------------- building blocks
def _dump(data) -> str:
    return yaml.safe_dump(data, sort_keys=False, default_flow_style=None, width=120)


def _rand(n: int, seed: int) -> bytes:
    return random.Random(seed).randbytes(n)


def alias_bomb(levels: int = 9, width: int = 9) -> str:
    """A flow sequence holding "billion laughs" levels: the last expands to width**levels strings."""
    parts = [f"&a0 [{', '.join(['lol'] * width)}]"]
    for i in range(1, levels):
        parts.append(f"&a{i} [{', '.join([f'*a{i - 1}'] * width)}]")
    return "[" + ", ".join(parts) + "]"


def deep_flow(depth: int = 5000) -> str:
    return "[" * depth + "]" * depth


def deep_mapping(depth: int = 5000) -> str:
    return "{a: " * depth + "1" + "}" * depth


def digits(n: int) -> str:
    return "9" * n


def motion_dict(**changes) -> dict:
    data = {
        "schema_version": 1, "kind": "kinteach-motion", "name": "fuzz base", "version": 1, "parent_version": None,
        "formulation": "joint", "robot": "ur5", "joint_names": list(UR),
        "parameters": {"K": 100.0, "D": 20.0, "n_bases": 5, "dt": 0.02, "width": 1.0, "alpha_x": 4.605170185988092,
                       "regularization": 1e-8},
        "weights": [[0.0] * 5 for _ in UR], "start": list(HOME), "goal": [h + 0.2 for h in HOME], "duration": 1.0,
        "source": {"path": "", "sha256": ""}, "created": "2025-01-01T00:00:00+00:00", "notes": "",
    }
    for key, value in changes.items():
        if value is _DELETE:
            data.pop(key)
        else:
            data[key] = value
    return data


_DELETE = object()


def rosdmp_dict(**changes) -> dict:
    base = motion_dict(formulation="rosdmp", weights=[[0.0] * 4 for _ in UR],
                       parameters={"K": [100.0] * 6, "D": [20.0] * 6, "n_bases": 4, "dt": 0.02, "integrate_iter": 1,
                                   "basis": "fourier"})
    base.update(changes)
    return base


def motion_with_params(**params) -> str:
    data = motion_dict()
    data["parameters"] = {**data["parameters"], **params}
    return _dump(data)


def with_raw(data: dict, key: str, raw: str) -> str:
    """``data`` as YAML with top-level ``key``'s value replaced by (or added as) raw YAML text."""
    lines = _dump(data).splitlines()
    out = [f"{key}: {raw}" if line.startswith(f"{key}:") else line for line in lines]
    if not any(line.startswith(f"{key}:") for line in lines):
        out.append(f"{key}: {raw}")
    return "\n".join(out) + "\n"


def motion_raw(key: str, raw: str) -> str:
    """The valid motion with ``key``'s value replaced by raw YAML text."""
    return with_raw(motion_dict(), key, raw)


def motion_param_raw(param: str, raw: str) -> str:
    """The valid motion with parameters.``param`` given as raw YAML text."""
    params = motion_dict()["parameters"]
    params.pop(param, None)
    inner = ", ".join(f"{k}: {json.dumps(v)}" for k, v in params.items())
    return motion_raw("parameters", "{" + inner + (", " if inner else "") + f"{param}: {raw}" + "}")


def scene_dict(**changes) -> dict:
    data = {
        "schema_version": 1, "name": "fuzz cell", "robot_base": {"xyz": [0, 0, 0], "rpy": [0, 0, 0]},
        "table": {"size": [1.0, 1.0], "thickness": 0.1, "center": [0, 0], "top": 0.0},
        "tool": {"name": "gripper", "tcp": {"xyz": [0, 0, 0.15], "rpy": [0, 0, 0]},
                 "shapes": [{"name": "body", "type": "cylinder", "radius": 0.04, "length": 0.08, "xyz": [0, 0, 0.045]}]},
        "obstacles": [{"name": "bin", "type": "box", "size": [0.2, 0.2, 0.1], "xyz": [0.45, 0.3, 0.05]}],
    }
    for key, value in changes.items():
        if value is _DELETE:
            data.pop(key)
        else:
            data[key] = value
    return data


def scene_text(**changes) -> str:
    return _dump(scene_dict(**changes))


def scene_obstacle(obstacle: dict) -> str:
    return scene_text(obstacles=[obstacle])


def scene_raw(key: str, raw: str) -> str:
    """The valid scene with ``key``'s value replaced by raw YAML text."""
    return with_raw(scene_dict(), key, raw)


_RESPONSE = "!!python/object/new:dmp.srv._LearnDMPFromDemo.LearnDMPFromDemoResponse"
_DMPDATA = "!!python/object/new:dmp.msg._DMPData.DMPData"


def thesis_text(*, weights: list[str] | None = None, k: str = "100.0", d: str = "20.0", tau: str = "1.0",
                joints: str | None = None, initial: str | None = None, final: str | None = None,
                name: str = "!!python/unicode 'fuzz_demo.bag'", duration: str = "1.02", n: int = 6,
                entry: str | None = None, extra: str = "", drop: tuple[str, ...] = ()) -> str:
    """A thesis ``*.bag.yaml`` (ROS DMP LearnDMPFromDemo response pickled to YAML), small."""
    weights = weights or ["!!python/tuple [0.1, -0.2, 0.3, -0.1]"] * n
    entries = []
    for i in range(n):
        entries.append(entry if entry is not None else
                       f"  - - {_DMPDATA}\n      state:\n      - {k}\n      - {d}\n      - {weights[i]}\n"
                       f"      - !!python/tuple []\n      - !!python/tuple []\n")
    parts = {
        "computed_dmp": f"computed_dmp: {_RESPONSE}\n  state:\n" + "".join(
            (e if j == 0 else e.replace("  - - ", "    - ", 1)) for j, e in enumerate(entries)) + f"  - {tau}\n",
        "duration": f"duration: {duration}\n",
        "final_pose": f"final_pose: {final or json.dumps([h + 0.2 for h in HOME])}\n",
        "initial_pose": f"initial_pose: {initial or json.dumps(list(HOME))}\n",
        "joints": f"joints: {joints or '[' + ', '.join(UR) + ']'}\n",
        "name": f"name: {name}\n",
    }
    return "".join(text for key, text in parts.items() if key not in drop) + extra


def csv_text(rows: list[list[str]] | None = None, header: list[str] | None = None, newline: str = "\n",
             bom: bool = False) -> str:
    header = header if header is not None else ["t", *UR]
    rows = rows if rows is not None else valid_rows()
    text = newline.join(",".join(r) for r in [header, *rows]) + newline
    return ("\ufeff" if bom else "") + text


def valid_rows(n: int = 21, duration: float = 2.0) -> list[list[str]]:
    rows = []
    for i in range(n):
        s = i / (n - 1)
        blend = 3 * s * s - 2 * s * s * s
        rows.append([repr(round(duration * s, 6)), *(repr(round(h + 0.2 * blend, 9)) for h in HOME)])
    return rows


def _swapped_rows(a: int, b: int) -> list[list[str]]:
    rows = valid_rows()
    rows[a], rows[b] = rows[b], rows[a]
    return rows


def rows_with(changes: dict[tuple[int, int], str], n: int = 21) -> list[list[str]]:
    rows = valid_rows(n)
    for (r, c), value in changes.items():
        rows[r][c] = value
    return rows


# --------------------------------------------------------------------------- motions
_motion_info_any = expect(info=(0, 2))  # schema-valid but unusable: info may summarise it, plan must refuse
M: list[Entry] = [
    Entry("motion", "valid_joint.yaml", "a small valid joint-DMP motion (5 bases, UR joints)", "valid: info 0, plan 0",
          expect((0,)), lambda: _dump(motion_dict())),
    Entry("motion", "valid_rosdmp.yaml", "a small valid ROS-DMP motion", "valid: info 0, plan 0",
          expect((0,)), lambda: _dump(rosdmp_dict())),
    Entry("motion", "valid_bom_crlf.yaml", "the valid motion with a UTF-8 BOM and CRLF line ends", "valid: 0",
          expect((0,)), lambda: "\ufeff" + _dump(motion_dict()).replace("\n", "\r\n")),
    Entry("motion", "empty.yaml", "an empty file", "2: empty, expected a motion mapping", content=lambda: ""),
    Entry("motion", "comments_only.yaml", "only a comment and blank lines (kind mentioned in the comment)", "2",
          content=lambda: "# kinteach-motion\n\n   \n"),
    Entry("motion", "binary.yaml", "2 KB of random bytes", "2: not UTF-8 text", content=lambda: _rand(2048, 1)),
    Entry("motion", "utf16.yaml", "the valid motion encoded as UTF-16", "2: not UTF-8 text",
          content=lambda: _dump(motion_dict()).encode("utf-16")),
    Entry("motion", "nul_byte.yaml", "the valid motion with a NUL byte inside the name", "2",
          content=lambda: _dump(motion_dict()).replace("fuzz base", "fuzz\x00base")),
    Entry("motion", "top_list.yaml", "a YAML list at the top (mentions kinteach-motion)", "2",
          content=lambda: "- kinteach-motion\n- 1\n"),
    Entry("motion", "top_scalar.yaml", "just the string kinteach-motion", "2", content=lambda: "kinteach-motion\n"),
    Entry("motion", "alias_bomb_notes.yaml", "billion laughs (9 levels × 9 aliases) in notes", "2 at once (notes must be text)",
          content=lambda: motion_raw("notes", alias_bomb())),
    Entry("motion", "alias_bomb_name.yaml", "billion laughs as the motion's name", "2 at once",
          content=lambda: motion_raw("name", alias_bomb())),
    Entry("motion", "alias_bomb_unknown_key.yaml", "billion laughs under an unknown key", "2 at once (unknown key)",
          content=lambda: motion_raw("lol", alias_bomb())),
    Entry("motion", "alias_bomb_parameter.yaml", "billion laughs as parameters.basis", "2 at once",
          content=lambda: motion_param_raw("basis", alias_bomb())),
    Entry("motion", "deep_flow_5000.yaml", "weights: 5000 nested flow sequences", "2 (not a recursion crash)",
          content=lambda: motion_raw("weights", deep_flow())),
    Entry("motion", "deep_mapping_5000.yaml", "notes: 5000 nested flow mappings", "2",
          content=lambda: motion_raw("notes", deep_mapping())),
    Entry("motion", "deep_block_5000.yaml", "notes: 5000 nested block sequences on one line ('- - - … x')", "2",
          content=lambda: motion_raw("notes", "\n  " + "- " * 5000 + "x")),
    Entry("motion", "int400_duration.yaml", "duration: a 400-digit integer", "2: not a usable number of seconds",
          content=lambda: motion_raw("duration", digits(400))),
    Entry("motion", "int400_weight.yaml", "weights[0][0]: a 400-digit integer", "2",
          content=lambda: motion_raw("weights", "[[" + digits(400) + ", 0, 0, 0, 0]" + ", [0, 0, 0, 0, 0]" * 5 + "]")),
    Entry("motion", "int400_n_bases.yaml", "parameters.n_bases: a 400-digit integer", "plan 2; info may summarise (0)",
          _motion_info_any, lambda: motion_param_raw("n_bases", digits(400))),
    Entry("motion", "int400_K.yaml", "parameters.K: a 400-digit integer", "plan 2; info 0 or 2",
          _motion_info_any, lambda: motion_param_raw("K", digits(400))),
    Entry("motion", "int5000_duration.yaml", "duration: a 5000-digit integer (over Python's int-string limit)", "2",
          content=lambda: motion_raw("duration", digits(5000))),
    Entry("motion", "int5000_version.yaml", "version: a 5000-digit integer", "2",
          content=lambda: motion_raw("version", digits(5000))),
    Entry("motion", "hex4000_version.yaml", "version: a 4000-digit hexadecimal integer", "2",
          content=lambda: motion_raw("version", "0x" + "f" * 4000)),
    Entry("motion", "hex4000_duration.yaml", "duration: a 4000-digit hexadecimal integer", "2",
          content=lambda: motion_raw("duration", "0x" + "f" * 4000)),
    Entry("motion", "bool_maybe_notes.yaml", "notes: !!bool maybe (PyYAML's bool constructor raises KeyError)", "2",
          content=lambda: motion_raw("notes", "!!bool maybe")),
    Entry("motion", "timestamp_foo_created.yaml", "created: !!timestamp foo", "2",
          content=lambda: motion_raw("created", "!!timestamp foo")),
    Entry("motion", "month13_created.yaml", "created: 2020-13-45 (a date with a 13th month)", "2",
          content=lambda: motion_raw("created", "2020-13-45")),
    Entry("motion", "int_abc_version.yaml", "version: !!int abc", "2", content=lambda: motion_raw("version", "!!int abc")),
    Entry("motion", "python_apply_os_system.yaml", "name: !!python/object/apply:os.system [touch pwned]",
          "2, and nothing is executed (no file 'pwned' appears)",
          content=lambda: motion_raw("name", "!!python/object/apply:os.system ['touch pwned']")),
    Entry("motion", "python_apply_top.yaml", "the whole document is !!python/object/apply:os.system", "2, nothing executed",
          content=lambda: "!!python/object/apply:os.system ['touch pwned kinteach-motion']\n"),
    Entry("motion", "python_name.yaml", "notes: !!python/name:os.system", "2",
          content=lambda: motion_raw("notes", "!!python/name:os.system ''")),
    Entry("motion", "python_module.yaml", "notes: !!python/module:os", "2",
          content=lambda: motion_raw("notes", "!!python/module:os ''")),
    Entry("motion", "n_bases_1e8.yaml", "parameters.n_bases: 1e8 (YAML 1.1 reads this as a string)", "plan 2; info 0 or 2",
          _motion_info_any, lambda: motion_param_raw("n_bases", "1e8")),
    Entry("motion", "n_bases_1e8_float.yaml", "parameters.n_bases: 1.0e+8 (a float)", "plan 2 at once; info 0 or 2",
          _motion_info_any, lambda: motion_param_raw("n_bases", "1.0e+8")),
    Entry("motion", "n_bases_1e8_int.yaml", "parameters.n_bases: 100000000", "plan 2 at once; info 0 or 2",
          _motion_info_any, lambda: motion_param_raw("n_bases", "100000000")),
    Entry("motion", "rosdmp_integrate_iter_1e8.yaml", "ROS-DMP with integrate_iter: 100000000", "plan 2 at once; info 0 or 2",
          _motion_info_any, lambda: _dump(rosdmp_dict(parameters={**rosdmp_dict()["parameters"], "integrate_iter": 100000000}))),
    Entry("motion", "K_1e300.yaml", "parameters.K: 1e300", "plan 2 (an unstable system); info 0 or 2",
          _motion_info_any, lambda: motion_with_params(K=1e300)),
    Entry("motion", "K_string.yaml", "parameters.K: 'abc'", "plan 2; info 0 or 2", _motion_info_any,
          lambda: motion_with_params(K="abc")),
    Entry("motion", "K_negative.yaml", "parameters.K: -100", "plan 2; info 0 or 2", _motion_info_any,
          lambda: motion_with_params(K=-100.0)),
    Entry("motion", "K_nan.yaml", "parameters.K: .nan", "2", content=lambda: motion_param_raw("K", ".nan")),
    Entry("motion", "D_inf.yaml", "parameters.D: .inf", "2", content=lambda: motion_param_raw("D", ".inf")),
    Entry("motion", "dt_1e-300.yaml", "parameters.dt: 1e-300 (plan step)", "plan 2 at once; info 0 or 2",
          _motion_info_any, lambda: motion_with_params(dt=1e-300)),
    Entry("motion", "dt_negative.yaml", "parameters.dt: -0.01", "plan 2; info 0 or 2", _motion_info_any,
          lambda: motion_with_params(dt=-0.01)),
    Entry("motion", "alpha_x_1e-300.yaml", "parameters.alpha_x: 1e-300", "plan 2 or a quick plan; info 0 or 2",
          expect((0, 2)), lambda: motion_with_params(alpha_x=1e-300)),
    Entry("motion", "duration_1e300.yaml", "duration: 1e300 s", "plan 2 at once; info 0 or 2",
          _motion_info_any, lambda: _dump(motion_dict(duration=1e300))),
    Entry("motion", "duration_1e-300.yaml", "duration: 1e-300 s", "plan 2; info 0 or 2",
          _motion_info_any, lambda: _dump(motion_dict(duration=1e-300))),
    Entry("motion", "duration_nan.yaml", "duration: .nan", "2", content=lambda: motion_raw("duration", ".nan")),
    Entry("motion", "duration_inf.yaml", "duration: .inf", "2", content=lambda: motion_raw("duration", ".inf")),
    Entry("motion", "weight_nan.yaml", "a weight is .nan", "2",
          content=lambda: motion_raw("weights", "[[.nan, 0, 0, 0, 0]" + ", [0, 0, 0, 0, 0]" * 5 + "]")),
    Entry("motion", "start_inf.yaml", "start[0] is -.inf", "2",
          content=lambda: motion_raw("start", "[-.inf, -1.5708, 1.5708, -1.5708, -1.5708, 0.0]")),
    Entry("motion", "weights_1e308.yaml", "every weight is 1e308", "plan 2 (no finite plan); info 0 or 2",
          _motion_info_any, lambda: _dump(motion_dict(weights=[[1e308] * 5 for _ in UR]))),
    Entry("motion", "goal_1e308.yaml", "goal: 1e308 rad on every joint", "plan 2; info 0 or 2",
          _motion_info_any, lambda: _dump(motion_dict(goal=[1e308] * 6))),
    Entry("motion", "weights_string.yaml", "weights: 'abc'", "2", content=lambda: _dump(motion_dict(weights="abc"))),
    Entry("motion", "weights_ragged.yaml", "weight rows of different lengths", "2",
          content=lambda: _dump(motion_dict(weights=[[0.0] * 5] * 5 + [[0.0] * 3]))),
    Entry("motion", "weights_rows_missing.yaml", "5 weight rows for 6 joints", "2",
          content=lambda: _dump(motion_dict(weights=[[0.0] * 5] * 5))),
    Entry("motion", "weights_empty_rows.yaml", "6 empty weight rows", "2",
          content=lambda: _dump(motion_dict(weights=[[] for _ in UR]))),
    Entry("motion", "weights_count_mismatch.yaml", "7 weights per joint, n_bases 5", "plan 2; info 0 or 2",
          _motion_info_any, lambda: _dump(motion_dict(weights=[[0.0] * 7 for _ in UR]))),
    Entry("motion", "joint_names_int.yaml", "joint_names: 6", "2", content=lambda: _dump(motion_dict(joint_names=6))),
    Entry("motion", "joint_names_duplicate.yaml", "the same joint name six times", "2",
          content=lambda: _dump(motion_dict(joint_names=["a"] * 6))),
    Entry("motion", "joint_names_empty.yaml", "an empty joint name", "2",
          content=lambda: _dump(motion_dict(joint_names=["", *UR[1:]]))),
    Entry("motion", "parameters_list.yaml", "parameters: [1, 2]", "2", content=lambda: _dump(motion_dict(parameters=[1, 2]))),
    Entry("motion", "start_mapping.yaml", "start: {a: 1}", "2", content=lambda: _dump(motion_dict(start={"a": 1}))),
    Entry("motion", "start_short.yaml", "start has 5 values for 6 joints", "2",
          content=lambda: _dump(motion_dict(start=list(HOME[:5])))),
    Entry("motion", "duration_string.yaml", "duration: '2.0' (a string)", "2", content=lambda: _dump(motion_dict(duration="2.0"))),
    Entry("motion", "duration_bool.yaml", "duration: true", "2", content=lambda: _dump(motion_dict(duration=True))),
    Entry("motion", "created_int.yaml", "created: 5", "2", content=lambda: _dump(motion_dict(created=5))),
    Entry("motion", "robot_int.yaml", "robot: 5", "2", content=lambda: _dump(motion_dict(robot=5))),
    Entry("motion", "source_list.yaml", "source: [1]", "2", content=lambda: _dump(motion_dict(source=[1]))),
    Entry("motion", "version_float.yaml", "version: 1.5", "2", content=lambda: _dump(motion_dict(version=1.5))),
    Entry("motion", "parent_version_too_big.yaml", "parent_version 3 for version 1", "2",
          content=lambda: _dump(motion_dict(parent_version=3))),
    Entry("motion", "schema_version_2.yaml", "schema_version: 2", "2", content=lambda: _dump(motion_dict(schema_version=2))),
    Entry("motion", "kind_wrong.yaml", "kind: kinteach-motionX", "2", content=lambda: _dump(motion_dict(kind="kinteach-motionX"))),
    Entry("motion", "formulation_unknown.yaml", "formulation: spline", "2", content=lambda: _dump(motion_dict(formulation="spline"))),
    Entry("motion", "cartesian_no_robot.yaml", "a Cartesian motion with robot null (6 dims)", "plan 2 (needs --robot); info 0",
          expect(info=0), lambda: _dump(motion_dict(formulation="cartesian", robot=None,
                                                    joint_names=["x", "y", "z", "ex", "ey", "ez"]))),
    *[Entry("motion", f"missing_{key}.yaml", f"the key {key} is missing", "2", content=(lambda key=key: _dump(motion_dict(**{key: _DELETE}))))
      for key in ("schema_version", "kind", "name", "formulation", "joint_names", "parameters", "weights", "start", "goal",
                  "duration", "created")],
    Entry("motion", "missing_K.yaml", "parameters without K", "plan 2; info 0 or 2", _motion_info_any,
          lambda: _dump(motion_dict(parameters={"D": 20.0, "n_bases": 5, "dt": 0.02}))),
    Entry("motion", "unknown_key.yaml", "an unknown top-level key", "2", content=lambda: _dump(motion_dict(colour="red"))),
    Entry("motion", "unhashable_key.yaml", "a sequence used as a mapping key", "2",
          content=lambda: _dump(motion_dict()) + "? [a, b]\n: 1\n"),
    Entry("motion", "tab_indent.yaml", "a tab used for indentation", "2",
          content=lambda: _dump(motion_dict()).replace("- [0.0, 0.0, 0.0, 0.0, 0.0]", "\t- [0.0, 0.0, 0.0, 0.0, 0.0]", 1)),
    Entry("motion", "unterminated_quote.yaml", "a quoted name that never ends", "2",
          content=lambda: motion_raw("name", "'fuzz base")),
]

# ----------------------------------------------------------------------------- scenes
_scene_check_any = expect(info=(0, 2), check_scene=(1, 2))
S: list[Entry] = [
    Entry("scene", "valid.yaml", "a small valid scene (table, gripper, one box)", "valid: info 0, check 0 (or 1)",
          expect((0,), check_scene=(0, 1)), scene_text),
    Entry("scene", "valid_mesh.yaml", "a valid scene with an ASCII STL cube obstacle (meshes/cube.stl)", "valid: info 0, check 0/1",
          expect((0,), check_scene=(0, 1)),
          lambda: scene_obstacle({"name": "cube", "type": "mesh", "file": "meshes/cube.stl", "xyz": [0.45, -0.3, 0.05]})),
    Entry("scene", "empty.yaml", "an empty file", "2", content=lambda: ""),
    Entry("scene", "binary.yaml", "2 KB of random bytes", "2", content=lambda: _rand(2048, 2)),
    Entry("scene", "top_list.yaml", "a list at the top", "2", content=lambda: "- 1\n- 2\n"),
    Entry("scene", "alias_bomb_name.yaml", "billion laughs as the scene's name", "2 at once",
          content=lambda: scene_raw("name", alias_bomb())),
    Entry("scene", "alias_bomb_obstacle_name.yaml", "billion laughs as an obstacle's name", "2 at once",
          content=lambda: scene_raw("obstacles", "[{type: sphere, radius: 0.05, xyz: [0.5, 0.3, 0.1], name: " + alias_bomb() + "}]")),
    Entry("scene", "alias_bomb_unknown_key.yaml", "billion laughs under an unknown key", "2 at once",
          content=lambda: scene_raw("lol", alias_bomb())),
    Entry("scene", "deep_flow_5000.yaml", "obstacles: 5000 nested sequences", "2", content=lambda: scene_raw("obstacles", deep_flow())),
    Entry("scene", "deep_mapping_5000.yaml", "tool: 5000 nested mappings", "2", content=lambda: scene_raw("tool", deep_mapping())),
    Entry("scene", "int400_table_size.yaml", "table.size[0]: a 400-digit integer", "2",
          content=lambda: scene_raw("table", "{size: [" + digits(400) + ", 1.0], thickness: 0.1}")),
    Entry("scene", "int5000_schema_version.yaml", "schema_version: a 5000-digit integer", "2",
          content=lambda: scene_raw("schema_version", digits(5000))),
    Entry("scene", "python_apply_os_system.yaml", "name: !!python/object/apply:os.system", "2, nothing executed",
          content=lambda: scene_raw("name", "!!python/object/apply:os.system ['touch pwned']")),
    Entry("scene", "nan_xyz.yaml", "an obstacle at x = .nan", "2",
          content=lambda: scene_raw("obstacles", "[{name: b, type: sphere, radius: 0.05, xyz: [.nan, 0, 0]}]")),
    Entry("scene", "inf_radius.yaml", "an obstacle of radius .inf", "2",
          content=lambda: scene_raw("obstacles", "[{name: b, type: sphere, radius: .inf, xyz: [0.5, 0, 0]}]")),
    Entry("scene", "box_size_1e300.yaml", "a 1e300 m box obstacle", "check 1 or 2 (never 0); info 0 or 2", _scene_check_any,
          lambda: scene_obstacle({"name": "huge", "type": "box", "size": [1e300] * 3, "xyz": [0.5, 0.3, 0.0]})),
    Entry("scene", "obstacle_xyz_1e300.yaml", "an obstacle 1e300 m away", "check 0/1/2 quickly; info 0 or 2",
          expect((0, 2), check_scene=(0, 1, 2)),
          lambda: scene_obstacle({"name": "far", "type": "sphere", "radius": 0.1, "xyz": [1e300, 0, 0]})),
    Entry("scene", "tcp_1e300.yaml", "the tool centre point 1e300 m from the flange", "check 1 or 2; info 0 or 2",
          _scene_check_any, lambda: scene_text(tool={"name": "g", "tcp": {"xyz": [0, 0, 1e300]}, "shapes": []})),
    Entry("scene", "robot_base_rpy_1e300.yaml", "robot_base rpy of 1e300 rad", "check 0/1/2; info 0 or 2",
          expect((0, 2), check_scene=(0, 1, 2)), lambda: scene_text(robot_base={"xyz": [0, 0, 0], "rpy": [1e300, 0, 0]})),
    Entry("scene", "workspace_box_inverted.yaml", "workspace box with min above max", "2",
          content=lambda: scene_text(workspace={"type": "box", "min": [1, 1, 1], "max": [0, 0, 0]})),
    Entry("scene", "workspace_radius_zero.yaml", "workspace sphere of radius 0", "2",
          content=lambda: scene_text(workspace={"type": "sphere", "center": [0, 0, 0], "radius": 0})),
    Entry("scene", "workspace_type_unknown.yaml", "workspace type cone", "2", content=lambda: scene_text(workspace={"type": "cone"})),
    Entry("scene", "workspace_missing_radius.yaml", "workspace sphere without radius", "2",
          content=lambda: scene_text(workspace={"type": "sphere", "center": [0, 0, 0]})),
    Entry("scene", "table_thin.yaml", "a 1 cm table", "2",
          content=lambda: scene_text(table={"size": [1.0, 1.0], "thickness": 0.01})),
    Entry("scene", "missing_table.yaml", "no table", "2", content=lambda: scene_text(table=_DELETE)),
    Entry("scene", "missing_schema_version.yaml", "no schema_version", "2", content=lambda: scene_text(schema_version=_DELETE)),
    Entry("scene", "shape_type_unknown.yaml", "an obstacle of type cone", "2",
          content=lambda: scene_obstacle({"name": "c", "type": "cone", "xyz": [0.5, 0, 0]})),
    Entry("scene", "shapes_int.yaml", "tool.shapes: 5", "2", content=lambda: scene_text(tool={"name": "g", "shapes": 5})),
    Entry("scene", "obstacles_mapping.yaml", "obstacles: {a: 1}", "2", content=lambda: scene_text(obstacles={"a": 1})),
    Entry("scene", "obstacle_duplicate_name.yaml", "two obstacles named bin", "2",
          content=lambda: scene_text(obstacles=[{"name": "bin", "type": "sphere", "radius": 0.05, "xyz": [0.5, 0, 0]}] * 2)),
    Entry("scene", "mesh_missing_file.yaml", "a mesh obstacle whose file does not exist", "2",
          content=lambda: scene_obstacle({"name": "m", "type": "mesh", "file": "meshes/nope.stl"})),
    Entry("scene", "mesh_wrong_suffix.yaml", "a mesh file with suffix .ply", "2",
          content=lambda: scene_obstacle({"name": "m", "type": "mesh", "file": "meshes/cube.ply"})),
    Entry("scene", "mesh_truncated_stl.yaml", "a binary STL announcing 1000 triangles, holding 1", "2",
          content=lambda: scene_obstacle({"name": "m", "type": "mesh", "file": "meshes/truncated.stl"})),
    Entry("scene", "mesh_count_huge_stl.yaml", "a binary STL announcing 2^32-1 triangles", "2 at once",
          content=lambda: scene_obstacle({"name": "m", "type": "mesh", "file": "meshes/count_huge.stl"})),
    Entry("scene", "mesh_flat_stl.yaml", "an STL whose 4 vertices lie in one plane (no volume)",
          "2 (no usable volume) or a clean check 0/1; info 0 or 2", expect((0, 2), check_scene=(0, 1, 2)),
          lambda: scene_obstacle({"name": "m", "type": "mesh", "file": "meshes/flat.stl", "xyz": [0.5, 0.3, 0.05]})),
    Entry("scene", "mesh_nan_obj.yaml", "an OBJ with a nan vertex", "2",
          content=lambda: scene_obstacle({"name": "m", "type": "mesh", "file": "meshes/nan.obj"})),
    Entry("scene", "mesh_huge_obj.yaml", "an OBJ with vertices at ±1e300 m", "check 1 or 2; info 0 or 2", _scene_check_any,
          lambda: scene_obstacle({"name": "m", "type": "mesh", "file": "meshes/huge.obj"})),
    Entry("scene", "mesh_scale_1e300.yaml", "the cube mesh scaled by 1e300", "check 1 or 2; info 0 or 2", _scene_check_any,
          lambda: scene_obstacle({"name": "m", "type": "mesh", "file": "meshes/cube.stl", "scale": 1e300})),
]

MESHES: dict[str, Callable[[], bytes | str]] = {}


def _ascii_stl(triangles: list[tuple[tuple[float, float, float], ...]]) -> str:
    lines = ["solid fuzz"]
    for tri in triangles:
        lines += ["  facet normal 0 0 0", "    outer loop", *(f"      vertex {x} {y} {z}" for x, y, z in tri),
                  "    endloop", "  endfacet"]
    return "\n".join(lines + ["endsolid fuzz", ""])


def _cube_stl() -> str:
    c = [(x, y, z) for x in (-0.05, 0.05) for y in (-0.05, 0.05) for z in (-0.05, 0.05)]
    faces = [(0, 1, 3), (0, 3, 2), (4, 6, 7), (4, 7, 5), (0, 4, 5), (0, 5, 1), (2, 3, 7), (2, 7, 6), (0, 2, 6), (0, 6, 4),
             (1, 5, 7), (1, 7, 3)]
    return _ascii_stl([tuple(c[i] for i in f) for f in faces])


MESHES.update({
    "cube.stl": _cube_stl,
    "flat.stl": lambda: _ascii_stl([((0, 0, 0), (0.1, 0, 0), (0.1, 0.1, 0)), ((0, 0, 0), (0.1, 0.1, 0), (0, 0.1, 0))]),
    "truncated.stl": lambda: b"\0" * 80 + struct.pack("<I", 1000) + b"\0" * 50,
    "count_huge.stl": lambda: b"\0" * 80 + struct.pack("<I", 2**32 - 1) + b"\0" * 50,
    "nan.obj": lambda: "v 0 0 0\nv 1 0 0\nv 0 1 0\nv nan 0 1\n",
    "huge.obj": lambda: "".join(f"v {x} {y} {z}\n" for x in (-1e300, 1e300) for y in (-1e300, 1e300) for z in (-1e300, 1e300)),
})


def _gen_fifo_mesh(folder: Path) -> Path:
    import os
    (folder / "meshes").mkdir(exist_ok=True)
    fifo = folder / "meshes" / "fifo.stl"
    if not fifo.exists():
        os.mkfifo(fifo)
    path = folder / "mesh_fifo.yaml"
    path.write_text(scene_obstacle({"name": "m", "type": "mesh", "file": "meshes/fifo.stl"}))
    return path


def _gen_dev_zero_mesh(folder: Path) -> Path:
    (folder / "meshes").mkdir(exist_ok=True)
    link = folder / "meshes" / "zero.stl"
    if not link.is_symlink():
        link.symlink_to("/dev/zero")
    path = folder / "mesh_dev_zero.yaml"
    path.write_text(scene_obstacle({"name": "m", "type": "mesh", "file": "meshes/zero.stl"}))
    return path


S += [
    Entry("scene", "mesh_fifo.yaml", "a mesh file that is a FIFO nobody writes to (generated)", "2 at once, no hang",
          generate=_gen_fifo_mesh),
    Entry("scene", "mesh_dev_zero.yaml", "a mesh file that is a symlink to /dev/zero (generated)", "2 at once, no memory blow-up",
          generate=_gen_dev_zero_mesh),
]

# ---------------------------------------------------------------------- thesis motions
_thesis_info_any = expect(info=(0, 2))  # well-formed but unusable: info may summarise, import must refuse
T: list[Entry] = [
    Entry("thesis", "valid_small.bag.yaml", "a valid thesis motion: 6 DMPs × 4 weights", "valid: info 0, import 0",
          expect((0,)), thesis_text),
    Entry("thesis", "python_apply_entry.bag.yaml", "a dmp_list entry is !!python/object/apply:os.system", "2, nothing executed",
          content=lambda: thesis_text(entry="  - - !!python/object/apply:os.system ['touch pwned']\n")),
    Entry("thesis", "python_new_os_system.bag.yaml", "computed_dmp is !!python/object/new:os.system", "2, nothing executed",
          content=lambda: thesis_text().replace(_RESPONSE, "!!python/object/new:os.system", 1).replace(
              "  state:\n", "  args: ['touch pwned']\n  state:\n", 1)),
    Entry("thesis", "python_name.bag.yaml", "name: !!python/name:os.system", "2",
          content=lambda: thesis_text(name="!!python/name:os.system ''")),
    Entry("thesis", "dmpdata_listitems.bag.yaml", "a DMPData with an extra listitems key", "2",
          content=lambda: thesis_text().replace("      state:\n", "      listitems: [1]\n      state:\n", 1)),
    Entry("thesis", "dmpdata_scalar.bag.yaml", "a DMPData tag on a scalar", "2",
          content=lambda: thesis_text(entry=f"  - - {_DMPDATA} 'x'\n")),
    Entry("thesis", "alias_bomb_duration.bag.yaml", "billion laughs as the demo duration", "2 at once",
          content=lambda: thesis_text(duration=alias_bomb())),
    Entry("thesis", "alias_bomb_name.bag.yaml", "billion laughs as the name", "2 at once",
          content=lambda: thesis_text(name=alias_bomb())),
    Entry("thesis", "alias_bomb_joints.bag.yaml", "joints: six billion-laughs lists", "2 at once",
          content=lambda: thesis_text(joints="[" + ", ".join([alias_bomb()] + ["*a8"] * 5) + "]")),
    Entry("thesis", "deep_flow_5000.bag.yaml", "joints: 5000 nested sequences", "2", content=lambda: thesis_text(joints=deep_flow())),
    Entry("thesis", "int400_tau.bag.yaml", "tau: a 400-digit integer", "2", content=lambda: thesis_text(tau=digits(400))),
    Entry("thesis", "int5000_K.bag.yaml", "K: a 5000-digit integer", "2", content=lambda: thesis_text(k=digits(5000))),
    Entry("thesis", "hex4000_K.bag.yaml", "K: a 4000-digit hexadecimal integer", "2",
          content=lambda: thesis_text(k="0x" + "f" * 4000)),
    Entry("thesis", "bool_maybe_tau.bag.yaml", "tau: !!bool maybe", "2", content=lambda: thesis_text(tau="!!bool maybe")),
    Entry("thesis", "tau_nan.bag.yaml", "tau: .nan", "2", content=lambda: thesis_text(tau=".nan")),
    Entry("thesis", "tau_zero.bag.yaml", "tau: 0", "2", content=lambda: thesis_text(tau="0.0")),
    Entry("thesis", "tau_1e300.bag.yaml", "tau: 1e300 s", "import 2 (no motion lasts 1e300 s); info 0 or 2",
          _thesis_info_any, lambda: thesis_text(tau="1.0e+300")),
    Entry("thesis", "K_1e300.bag.yaml", "every K is 1e300", "import 2; info 0 or 2", _thesis_info_any,
          lambda: thesis_text(k="1.0e+300")),
    Entry("thesis", "K_nan.bag.yaml", "every K is .nan", "import 2 (it would write a motion file it cannot read); info 0 or 2",
          _thesis_info_any, lambda: thesis_text(k=".nan")),
    Entry("thesis", "D_negative.bag.yaml", "every D is -20", "import 2; info 0 or 2", _thesis_info_any,
          lambda: thesis_text(d="-20.0")),
    Entry("thesis", "weights_nan.bag.yaml", "a weight is .nan", "2",
          content=lambda: thesis_text(weights=["!!python/tuple [.nan, 0.0, 0.0, 0.0]"] * 6)),
    Entry("thesis", "weights_1e308.bag.yaml", "every weight is 1e308", "import 2; info 0 or 2", _thesis_info_any,
          lambda: thesis_text(weights=["!!python/tuple [1.0e+308, 1.0e+308, 1.0e+308, 1.0e+308]"] * 6)),
    Entry("thesis", "weights_empty.bag.yaml", "every DMP has zero weights", "import 2 (it would write an unreadable motion); info 0 or 2",
          _thesis_info_any, lambda: thesis_text(weights=["!!python/tuple []"] * 6)),
    Entry("thesis", "weights_ragged.bag.yaml", "DMPs with 4 and 3 weights", "2",
          content=lambda: thesis_text(weights=["!!python/tuple [0.1, 0.2, 0.3, 0.4]"] * 5 + ["!!python/tuple [0.1, 0.2, 0.3]"])),
    Entry("thesis", "weights_string.bag.yaml", "weights are the string 'abc'", "2", content=lambda: thesis_text(weights=["abc"] * 6)),
    Entry("thesis", "lengths_mismatch.bag.yaml", "6 DMPs but 5 joints", "2",
          content=lambda: thesis_text(joints="[" + ", ".join(UR[:5]) + "]")),
    Entry("thesis", "joints_duplicate.bag.yaml", "the same joint name six times", "import 2 (unreadable motion); info 0 or 2",
          _thesis_info_any, lambda: thesis_text(joints="[a, a, a, a, a, a]")),
    Entry("thesis", "joints_empty_string.bag.yaml", "an empty joint name", "import 2; info 0 or 2", _thesis_info_any,
          lambda: thesis_text(joints="['', " + ", ".join(UR[1:]) + "]")),
    Entry("thesis", "initial_pose_int.bag.yaml", "initial_pose: 5", "2", content=lambda: thesis_text(initial="5")),
    Entry("thesis", "missing_computed_dmp.bag.yaml", "no computed_dmp", "2",
          content=lambda: thesis_text(drop=("computed_dmp",)) + "x: " + _RESPONSE.replace("!!", "") + "\n"),
    Entry("thesis", "missing_joints.bag.yaml", "no joints", "2", content=lambda: thesis_text(drop=("joints",))),
    Entry("thesis", "missing_final_pose.bag.yaml", "no final_pose", "2", content=lambda: thesis_text(drop=("final_pose",))),
    Entry("thesis", "state_short.bag.yaml", "a DMPData state with only K", "2",
          content=lambda: thesis_text(entry=f"  - - {_DMPDATA}\n      state:\n      - 100.0\n")),
    Entry("thesis", "dmp_list_int.bag.yaml", "the response's dmp_list is 5", "2",
          content=lambda: f"computed_dmp: {_RESPONSE}\n  state:\n  - 5\n  - 1.0\n" + thesis_text(drop=("computed_dmp",))),
    Entry("thesis", "tuple_on_mapping.bag.yaml", "!!python/tuple on a mapping", "2",
          content=lambda: thesis_text(weights=["!!python/tuple {a: 1}"] * 6)),
    Entry("thesis", "unicode_on_sequence.bag.yaml", "!!python/unicode on a sequence", "2",
          content=lambda: thesis_text(name="!!python/unicode [a, b]")),
    Entry("thesis", "top_list.bag.yaml", "a list at the top (with the response tag)", "2",
          content=lambda: f"- {_RESPONSE}\n  state: []\n"),
    Entry("thesis", "empty.bag.yaml", "an empty file", "2", content=lambda: ""),
    Entry("thesis", "binary.bag.yaml", "random bytes", "2", content=lambda: _rand(2048, 3)),
]

# ------------------------------------------------------------------ recording sidecars
#: A bag folder named "rec" (ROS 2, sqlite3, written by the product's writer) whose sidecar is replaced.
SIDECAR_BAG = "rec"
_sidecar_any = expect((0, 2))  # the bag itself is fine: reading it anyway (0) or refusing (2) are both right


def _kinteach(**changes) -> str:
    data = {"format": "kinteach-recording", "format_version": 1, "robot": "ur5", "joint_names": list(UR), "rate_hz": 125.0,
            "scene": "", "notes": "", "started": ""}
    for key, value in changes.items():
        if value is _DELETE:
            data.pop(key)
        else:
            data[key] = value
    return _dump(data)


def _kinteach_raw(key: str, raw: str) -> str:
    return with_raw(yaml.safe_load(_kinteach()), key, raw)


def metadata_dict(**changes) -> dict:
    topic = {"name": "/joint_states", "offered_qos_profiles": [], "serialization_format": "cdr",
             "type": "sensor_msgs/msg/JointState", "type_description_hash": ""}
    info = {
        "compression_format": "", "compression_mode": "", "custom_data": {"kinteach.robot": "ur5"},
        "duration": {"nanoseconds": 312000000},
        "files": [{"duration": {"nanoseconds": 312000000}, "message_count": 40, "path": f"{SIDECAR_BAG}.db3",
                   "starting_time": {"nanoseconds_since_epoch": 0}}],
        "message_count": 40, "relative_file_paths": [f"{SIDECAR_BAG}.db3"], "ros_distro": "rosbags",
        "starting_time": {"nanoseconds_since_epoch": 0}, "storage_identifier": "sqlite3",
        "topics_with_message_count": [{"message_count": 40, "topic_metadata": topic}], "version": 9,
    }
    info.update(changes)
    return {"rosbag2_bagfile_information": info}


def _metadata(**changes) -> str:
    return _dump(metadata_dict(**changes))


def _metadata_raw(key: str, raw: str) -> str:
    lines = _metadata().splitlines()
    return "\n".join(f"  {key}: {raw}" if line.startswith(f"  {key}:") else line for line in lines) + "\n"


RS: list[Entry] = [
    Entry("recording_sidecar", "kinteach/valid.yaml", "the sidecar the product writes", "valid: info/import/learn 0",
          expect((0,)), _kinteach),
    Entry("recording_sidecar", "kinteach/empty.yaml", "an empty kinteach.yaml", "0 (sidecar ignored, with a note) or 2",
          _sidecar_any, lambda: ""),
    Entry("recording_sidecar", "kinteach/binary.yaml", "random bytes", "0 or 2", _sidecar_any, lambda: _rand(1024, 4)),
    Entry("recording_sidecar", "kinteach/alias_bomb_notes.yaml", "billion laughs as notes", "0 or 2, at once", _sidecar_any,
          lambda: _kinteach_raw("notes", alias_bomb())),
    Entry("recording_sidecar", "kinteach/deep_flow_5000.yaml", "notes: 5000 nested sequences", "0 or 2", _sidecar_any,
          lambda: _kinteach_raw("notes", deep_flow())),
    Entry("recording_sidecar", "kinteach/int5000_rate.yaml", "rate_hz: a 5000-digit integer", "0 or 2", _sidecar_any,
          lambda: _kinteach_raw("rate_hz", digits(5000))),
    Entry("recording_sidecar", "kinteach/int400_rate.yaml", "rate_hz: a 400-digit integer", "0 or 2", _sidecar_any,
          lambda: _kinteach_raw("rate_hz", digits(400))),
    Entry("recording_sidecar", "kinteach/python_apply.yaml", "robot: !!python/object/apply:os.system", "0 or 2, nothing executed",
          _sidecar_any, lambda: _kinteach_raw("robot", "!!python/object/apply:os.system ['touch pwned']")),
    Entry("recording_sidecar", "kinteach/rate_nan.yaml", "rate_hz: .nan", "0 or 2", _sidecar_any,
          lambda: _kinteach_raw("rate_hz", ".nan")),
    Entry("recording_sidecar", "kinteach/joint_names_int.yaml", "joint_names: 6", "0 or 2", _sidecar_any,
          lambda: _kinteach(joint_names=6)),
    Entry("recording_sidecar", "kinteach/top_list.yaml", "a list at the top", "0 or 2", _sidecar_any, lambda: "- 1\n"),
    Entry("recording_sidecar", "kinteach/missing_robot.yaml", "no robot key", "0 or 2", _sidecar_any,
          lambda: _kinteach(robot=_DELETE)),
    Entry("recording_sidecar", "kinteach/robot_traversal.yaml", "robot: ../../../etc/passwd", "0 or 2", _sidecar_any,
          lambda: _kinteach(robot="../../../etc/passwd")),
    Entry("recording_sidecar", "metadata/valid.yaml", "a metadata.yaml as rosbags writes it", "valid: 0", expect((0,)), _metadata),
    Entry("recording_sidecar", "metadata/empty.yaml", "an empty metadata.yaml", "2", content=lambda: ""),
    Entry("recording_sidecar", "metadata/binary.yaml", "random bytes", "2", content=lambda: _rand(1024, 5)),
    Entry("recording_sidecar", "metadata/alias_bomb_custom_data.yaml", "billion laughs in custom_data", "0 or 2, at once",
          _sidecar_any, lambda: _metadata_raw("custom_data", "{kinteach.notes: " + alias_bomb() + "}")),
    Entry("recording_sidecar", "metadata/alias_bomb_ros_distro.yaml", "billion laughs as ros_distro", "0 or 2, at once",
          _sidecar_any, lambda: _metadata_raw("ros_distro", alias_bomb())),
    Entry("recording_sidecar", "metadata/deep_flow_5000.yaml", "custom_data: 5000 nested sequences", "2 (or 0)", _sidecar_any,
          lambda: _metadata_raw("custom_data", deep_flow())),
    Entry("recording_sidecar", "metadata/int5000_message_count.yaml", "message_count: a 5000-digit integer", "0 or 2",
          _sidecar_any, lambda: _metadata_raw("message_count", digits(5000))),
    Entry("recording_sidecar", "metadata/python_apply.yaml", "ros_distro: !!python/object/apply:os.system", "2, nothing executed",
          expect((0, 2)), lambda: _metadata_raw("ros_distro", "!!python/object/apply:os.system ['touch pwned']")),
    Entry("recording_sidecar", "metadata/version_999.yaml", "version: 999", "2", content=lambda: _metadata(version=999)),
    Entry("recording_sidecar", "metadata/storage_mcap.yaml", "storage_identifier mcap for an sqlite file", "2",
          content=lambda: _metadata(storage_identifier="mcap")),
    Entry("recording_sidecar", "metadata/path_traversal.yaml", "relative_file_paths: ../../../../../../etc/passwd", "2",
          content=lambda: _metadata(relative_file_paths=["../../../../../../../../etc/passwd"])),
    Entry("recording_sidecar", "metadata/path_dev_zero.yaml", "relative_file_paths: /dev/zero", "2 at once",
          content=lambda: _metadata(relative_file_paths=["/dev/zero"])),
    Entry("recording_sidecar", "metadata/files_missing.yaml", "relative_file_paths names a missing file", "2",
          content=lambda: _metadata(relative_file_paths=["nope.db3"])),
    Entry("recording_sidecar", "metadata/files_twice.yaml", "the database listed twice", "0 (duplicates dropped, noted) or 2",
          _sidecar_any, lambda: _metadata(relative_file_paths=[f"{SIDECAR_BAG}.db3"] * 2)),
    Entry("recording_sidecar", "metadata/missing_topics.yaml", "no topics_with_message_count", "0 or 2", _sidecar_any,
          lambda: _dump({"rosbag2_bagfile_information": {k: v for k, v in metadata_dict()["rosbag2_bagfile_information"].items()
                                                        if k != "topics_with_message_count"}})),
    Entry("recording_sidecar", "metadata/topics_int.yaml", "topics_with_message_count: 5", "2",
          content=lambda: _metadata(topics_with_message_count=5)),
    Entry("recording_sidecar", "metadata/message_count_huge.yaml", "message_count 10^30", "0 or 2", _sidecar_any,
          lambda: _metadata(message_count=10**30)),
    Entry("recording_sidecar", "metadata/type_string.yaml", "/joint_states declared as std_msgs/msg/String",
          "info 0 or 2; import/learn 2", expect(info=(0, 2)),
          lambda: _metadata(topics_with_message_count=[{"message_count": 40, "topic_metadata": {
              "name": "/joint_states", "offered_qos_profiles": [], "serialization_format": "cdr",
              "type": "std_msgs/msg/String", "type_description_hash": ""}}])),
    Entry("recording_sidecar", "metadata/serialization_ros1.yaml", "serialization_format ros1", "2 (or 0 if it reads)",
          _sidecar_any,
          lambda: _metadata(topics_with_message_count=[{"message_count": 40, "topic_metadata": {
              "name": "/joint_states", "offered_qos_profiles": [], "serialization_format": "ros1",
              "type": "sensor_msgs/msg/JointState", "type_description_hash": ""}}])),
]


def _gen_sidecar_dir(folder: Path) -> Path:
    bag = base_bag(folder / "sidecar_is_folder" / SIDECAR_BAG)
    (bag / "kinteach.yaml").unlink()
    (bag / "kinteach.yaml").mkdir()
    return bag


RS += [Entry("recording_sidecar", "kinteach/is_a_folder", "kinteach.yaml is a folder (generated)", "0 or 2", _sidecar_any,
             generate=_gen_sidecar_dir)]

# -------------------------------------------------------------------------------- CSV
_rec_ok_plan_bad = expect((0,), check=2)  # a fine recording (sorted, noted) but not a plan
C: list[Entry] = [
    Entry("csv", "valid.csv", "a valid 2 s UR plan, 21 rows", "valid: all 0", expect((0,)), csv_text),
    Entry("csv", "bom.csv", "the valid plan with a UTF-8 BOM", "valid: all 0", expect((0,)), lambda: csv_text(bom=True)),
    Entry("csv", "crlf.csv", "the valid plan with CRLF line ends", "valid: all 0", expect((0,)), lambda: csv_text(newline="\r\n")),
    Entry("csv", "bom_crlf.csv", "BOM and CRLF", "valid: all 0", expect((0,)), lambda: csv_text(newline="\r\n", bom=True)),
    Entry("csv", "duplicate_joint.csv", "shoulder_pan_joint twice in the header", "2",
          content=lambda: csv_text(header=["t", *UR[:5], UR[0]])),
    Entry("csv", "empty_joint_name.csv", "an empty joint name in the header", "2",
          content=lambda: csv_text(header=["t", "", *UR[1:]])),
    Entry("csv", "nan.csv", "a position is nan", "2", content=lambda: csv_text(rows_with({(5, 2): "nan"}))),
    Entry("csv", "inf.csv", "a position is -inf", "2", content=lambda: csv_text(rows_with({(5, 2): "-inf"}))),
    Entry("csv", "nan_time.csv", "a time is nan", "2", content=lambda: csv_text(rows_with({(5, 0): "nan"}))),
    Entry("csv", "1e308.csv", "a position is 1e308 rad", "check 1 or 2, learn 2; info/import 0 or 2",
          expect((0, 2), learn=2, check=(1, 2)), lambda: csv_text(rows_with({(5, 2): "1e308"}))),
    Entry("csv", "1e309.csv", "a position is 1e309 (overflows to inf)", "2", content=lambda: csv_text(rows_with({(5, 2): "1e309"}))),
    Entry("csv", "times_not_increasing.csv", "rows 5 and 6 swapped", "recordings: 0 (sorted, noted); check 2",
          _rec_ok_plan_bad, lambda: csv_text(_swapped_rows(5, 6))),
    Entry("csv", "times_duplicate.csv", "row 5's time repeated in row 6", "recordings: 0 (dropped, noted); check 2",
          _rec_ok_plan_bad, lambda: csv_text(rows_with({(6, 0): valid_rows()[5][0]}))),
    Entry("csv", "time_1e12.csv", "the last time is 1e12 s", "info 0/2, import 2 (beyond a recording's 2^31 s), learn 0/2, check 0/1/2",
          expect((0, 2), import_=2, check=(0, 1, 2)), lambda: csv_text(rows_with({(20, 0): "1e12"}))),
    Entry("csv", "time_1e300.csv", "the last time is 1e300 s", "recordings 2 (not representable in ns); check 0/1/2",
          expect(check=(0, 1, 2)), lambda: csv_text(rows_with({(20, 0): "1e300"}))),
    Entry("csv", "time_negative.csv", "times start at -1 s", "0 or 2 everywhere; check 0/1/2", expect((0, 2), check=(0, 1, 2)),
          lambda: csv_text([[repr(float(r[0]) - 1.0), *r[1:]] for r in valid_rows()])),
    Entry("csv", "one_row.csv", "the header and one row", "2 (at least 2 samples)", content=lambda: csv_text(valid_rows()[:1])),
    Entry("csv", "header_only.csv", "only the header", "2", content=lambda: csv_text([])),
    Entry("csv", "empty.csv", "an empty file", "2", content=lambda: ""),
    Entry("csv", "blank_lines.csv", "only blank lines and commas", "2", content=lambda: "\n\n , ,\n\n"),
    Entry("csv", "missing_joint.csv", "wrist_3_joint missing (5 joints)", "recordings 0; check 2", _rec_ok_plan_bad,
          lambda: csv_text([r[:6] for r in valid_rows()], header=["t", *UR[:5]])),
    Entry("csv", "extra_joint.csv", "a 7th column 'gripper'", "recordings 0; check 2 (unknown joint)", _rec_ok_plan_bad,
          lambda: csv_text([[*r, "0.0"] for r in valid_rows()], header=["t", *UR, "gripper"])),
    Entry("csv", "no_t_header.csv", "the first column is 'time'", "2", content=lambda: csv_text(header=["time", *UR])),
    Entry("csv", "t_only.csv", "the header is just 't'", "2", content=lambda: csv_text([[r[0]] for r in valid_rows()], header=["t"])),
    Entry("csv", "ragged_row.csv", "row 5 has one value too few", "2",
          content=lambda: csv_text([r[:-1] if i == 5 else r for i, r in enumerate(valid_rows())])),
    Entry("csv", "unterminated_quote.csv", "a cell opens a quote that never closes", "2",
          content=lambda: csv_text(rows_with({(5, 2): '"1.0'}))),
    Entry("csv", "quoted_newline.csv", "a quoted cell with a newline inside", "2",
          content=lambda: csv_text(rows_with({(5, 2): '"1.0\n2.0"'}))),
    Entry("csv", "nul_byte.csv", "a NUL byte inside a cell", "2", content=lambda: csv_text(rows_with({(5, 2): "1.0\x00"}))),
    Entry("csv", "semicolons.csv", "separated by semicolons", "2", content=lambda: csv_text().replace(",", ";")),
    Entry("csv", "binary.csv", "random bytes", "2", content=lambda: _rand(2048, 6)),
    Entry("csv", "utf16.csv", "the valid plan as UTF-16", "2", content=lambda: csv_text().encode("utf-16")),
    Entry("csv", "hex_float.csv", "a position written 0x1p-1", "2", content=lambda: csv_text(rows_with({(5, 2): "0x1p-1"}))),
]


def _gen_csv(name: str, make: Callable[[], str]) -> Callable[[Path], Path]:
    def generate(folder: Path) -> Path:
        path = folder / name
        path.write_text(make(), encoding="utf-8")
        return path

    return generate


C += [
    Entry("csv", "field_200k_time.csv", "a time cell of 200,000 digits (generated)", "2, with a short message",
          generate=_gen_csv("field_200k_time.csv", lambda: csv_text(rows_with({(5, 0): "1" * 200_000})))),
    Entry("csv", "field_100k_time.csv", "a time cell of 100,000 digits, under csv's field limit (generated)",
          "2, with a short message", generate=_gen_csv("field_100k_time.csv", lambda: csv_text(rows_with({(5, 0): "1" * 100_000})))),
    Entry("csv", "field_200k_joint_name.csv", "a joint named with 200,000 characters (generated)",
          "2 (or 0 for info/import/learn with a name that long), short message", expect((0, 2), check=2),
          generate=_gen_csv("field_200k_joint_name.csv", lambda: csv_text(header=["t", "j" * 200_000, *UR[1:]]))),
]

# ------------------------------------------------------------------------------- bags
_bag_read_any = expect((0, 2))


def _demo(n: int = 40, period: float = 0.008):
    import numpy as np

    t = np.arange(n) * period
    q = np.array(HOME) + 0.1 * np.sin(3 * t[:, None] + np.arange(6))
    return t, q


def base_bag(path: Path, n: int = 40) -> Path:
    """A small ROS 2 recording written with the product's own writer."""
    from kinteach_gui.storage.demonstration import Demonstration
    from kinteach_gui.storage.recording import write_recording

    path.parent.mkdir(parents=True, exist_ok=True)
    t, q = _demo(n)
    write_recording(Demonstration(t, q, UR, path, ""), path, "ur5")
    return path


def _writer_bag(path: Path, stamps, q, *, close: bool = True) -> Path:
    import numpy as np

    from kinteach_gui.storage.recording import RecordingInfo, RecordingWriter

    path.parent.mkdir(parents=True, exist_ok=True)
    writer = RecordingWriter(path, RecordingInfo("ur5", UR, 125.0))
    writer.write_block(np.asarray(stamps, dtype=np.int64), np.asarray(q, dtype=float))
    if close:
        writer.close()
    return path if close else writer


def _joint_state_bag(path: Path, messages_: list[tuple[int, list[str], list[float]]], msgtype: str | None = None) -> Path:
    """A ROS 2 sqlite bag with hand-made /joint_states messages (names and positions as given)."""
    import numpy as np
    from rosbags.rosbag2 import StoragePlugin, Writer

    from kinteach_gui.storage import messages

    path.parent.mkdir(parents=True, exist_ok=True)
    with Writer(path, version=9, storage_plugin=StoragePlugin.SQLITE3) as writer:
        if msgtype == "std_msgs/msg/String":
            c = writer.add_connection("/joint_states", msgtype, typestore=messages.TYPESTORE)
            String = messages.TYPESTORE.types[msgtype]
            for stamp, _, _ in messages_:
                writer.write(c, stamp, messages.TYPESTORE.serialize_cdr(String(data="hello"), msgtype))
        else:
            c = writer.add_connection("/joint_states", messages.JOINT_STATE, typestore=messages.TYPESTORE)
            for stamp, names, q in messages_:
                zeros = np.zeros(len(q))
                writer.write(c, stamp, messages.joint_state(stamp, tuple(names), np.array(q, dtype=float), zeros, zeros))
    return path


def _ur_messages(n: int = 40, period_ns: int = 8_000_000, names=UR) -> list[tuple[int, list[str], list[float]]]:
    t, q = _demo(n)
    return [(i * period_ns, list(names), list(q[i])) for i in range(n)]


def _ros1_bag(path: Path, n: int = 40) -> Path:
    import numpy as np
    from rosbags.rosbag1 import Writer as Ros1Writer
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS1_NOETIC)
    JointState, Header, Time = (store.types[k] for k in ("sensor_msgs/msg/JointState", "std_msgs/msg/Header",
                                                         "builtin_interfaces/msg/Time"))
    t, q = _demo(n)
    path.parent.mkdir(parents=True, exist_ok=True)
    with Ros1Writer(path) as writer:
        c = writer.add_connection("/joint_states", "sensor_msgs/msg/JointState", typestore=store)
        for i in range(n):
            stamp = 1_700_000_000_000_000_000 + i * 8_000_000
            sec, nsec = divmod(stamp, 1_000_000_000)
            msg = JointState(header=Header(seq=i, stamp=Time(sec=sec, nanosec=nsec), frame_id=""), name=list(UR),
                             position=q[i].astype(float), velocity=np.zeros(0), effort=np.zeros(0))
            writer.write(c, stamp, store.serialize_ros1(msg, "sensor_msgs/msg/JointState"))
    return path


def _mcap_folder(path: Path) -> Path:
    import numpy as np
    from rosbags.rosbag2 import StoragePlugin, Writer

    from kinteach_gui.storage import messages

    path.parent.mkdir(parents=True, exist_ok=True)
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        c = writer.add_connection("/joint_states", messages.JOINT_STATE, typestore=messages.TYPESTORE)
        for stamp, names, q in _ur_messages():
            writer.write(c, stamp, messages.joint_state(stamp, tuple(names), np.array(q), np.zeros(6), np.zeros(6)))
    return path


def _flip_position(path: Path, mask: int) -> Path:
    """Flip the bits ``mask`` of one recorded position inside the bag's database (as disk corruption would)."""
    db = next(path.glob("*.db3"))
    data = bytearray(db.read_bytes())
    t, q = _demo()
    old = struct.pack("<d", float(q[20, 1]))
    at = data.find(old)
    assert at >= 0 and data.find(old, at + 1) < 0, "the position to flip must occur exactly once"
    (bits,) = struct.unpack("<Q", old)
    data[at:at + 8] = struct.pack("<Q", bits ^ mask)
    db.write_bytes(bytes(data))
    return path


def _truncate(path: Path, size: int | float) -> Path:
    data = path.read_bytes()
    path.write_bytes(data[: int(size if size >= 1 else len(data) * size)])
    return path


def _gen(name: str, build: Callable[[Path], Path]) -> Callable[[Path], Path]:
    def generate(folder: Path) -> Path:
        return build(folder / name)

    return generate


def _bag_db3_alone(path: Path) -> Path:
    bag = base_bag(path.parent / "db3_alone_src")
    shutil.copy(bag / f"{bag.name}.db3", path)
    shutil.rmtree(bag)
    return path


def _bag_truncated_db3(size) -> Callable[[Path], Path]:
    def build(path: Path) -> Path:
        base_bag(path)
        _truncate(path / f"{path.name}.db3", size)
        return path

    return build


def _bag_killed_writer(path: Path) -> Path:
    """What a SIGKILL during recording leaves: the database and its write-ahead log, no metadata.yaml."""
    import numpy as np

    t, q = _demo(200, 0.004)  # 0.8 s: several commits
    source = path.parent / f".{path.name}-live"
    writer = _writer_bag(source, np.round(t * 1e9), q, close=False)
    writer._conn.commit()
    shutil.copytree(source, path)
    writer.close()
    shutil.rmtree(source)
    assert not (path / "metadata.yaml").exists()
    return path


def _bag_metadata_deleted(path: Path) -> Path:
    base_bag(path)
    (path / "metadata.yaml").unlink()
    return path


def _bag_only(files: dict[str, str]) -> Callable[[Path], Path]:
    def build(path: Path) -> Path:
        path.mkdir(parents=True)
        for name, text in files.items():
            (path / name).write_text(text)
        return path

    return build


def _bag_sqlite_no_tables(path: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    conn = sqlite3.connect(path)
    conn.execute("CREATE TABLE other (x INTEGER)")
    conn.commit()
    conn.close()
    return path


def _ros1_record_lengths(data: bytes) -> list[tuple[int, int, int]]:
    """(offset of header_len, header_len, data_len) of each ROS 1 record after the version line."""
    out, at = [], data.index(b"\n") + 1
    while at + 4 <= len(data):
        (hlen,) = struct.unpack_from("<I", data, at)
        if at + 8 + hlen > len(data):
            break
        (dlen,) = struct.unpack_from("<I", data, at + 4 + hlen)
        out.append((at, hlen, dlen))
        at += 8 + hlen + dlen
    return out


def _ros1_patched(patch: str) -> Callable[[Path], Path]:
    def build(path: Path) -> Path:
        _ros1_bag(path)
        data = bytearray(path.read_bytes())
        records = _ros1_record_lengths(bytes(data))
        at, hlen, _ = records[1]  # the first chunk
        if patch == "chunk_size":
            struct.pack_into("<I", data, at + 4 + hlen, 0x7FFFFFF0)
        elif patch == "header_len":
            struct.pack_into("<I", data, at, 0x7FFFFFF0)
        elif patch == "garbage":  # inside the last messages' data, not the connection's text
            end = at + 8 + hlen + struct.unpack_from("<I", data, at + 4 + hlen)[0]
            data[end - 400: end - 336] = b"\xff" * 64
        path.write_bytes(bytes(data))
        return path

    return build


def _mcap_file(truncate: float | None) -> Callable[[Path], Path]:
    def build(path: Path) -> Path:
        folder = _mcap_folder(path.parent / f"{path.stem}_src")
        shutil.copy(next(folder.glob("*.mcap")), path)
        shutil.rmtree(folder)
        if truncate is not None:
            _truncate(path, truncate)
        return path

    return build


def _mcap_folder_truncated(path: Path) -> Path:
    _mcap_folder(path)
    _truncate(next(path.glob("*.mcap")), 0.6)
    return path


def _stamps_1ns_then_1000s(path: Path) -> Path:
    import numpy as np

    t, q = _demo(21)
    stamps = np.concatenate([np.arange(20), [1000 * 10**9]])
    return _writer_bag(path, stamps, q)


def _stamps_equal(path: Path) -> Path:
    import numpy as np

    t, q = _demo(20)
    return _writer_bag(path, np.full(20, 5 * 10**9), q)


def _stamps_descending(path: Path) -> Path:
    import numpy as np

    t, q = _demo(40)
    return _writer_bag(path, (39 - np.arange(40)) * 8_000_000, q)


def _single_message(path: Path) -> Path:
    return _joint_state_bag(path, _ur_messages(1))


B: list[Entry] = [
    Entry("bag", "random.bag", "2 KB of random bytes named .bag", "2", content=lambda: _rand(2048, 7)),
    Entry("bag", "random.mcap", "2 KB of random bytes named .mcap", "2", content=lambda: _rand(2048, 8)),
    Entry("bag", "random.db3", "2 KB of random bytes named .db3", "2", content=lambda: _rand(2048, 9)),
    Entry("bag", "empty.bag", "an empty .bag", "2", content=lambda: b""),
    Entry("bag", "empty.mcap", "an empty .mcap", "2", content=lambda: b""),
    Entry("bag", "empty.db3", "an empty .db3", "2", content=lambda: b""),
    Entry("bag", "zeros.db3", "4 KB of zero bytes named .db3", "2", content=lambda: b"\0" * 4096),
    Entry("bag", "ros1_version_only.bag", "only the line '#ROSBAG V2.0'", "2", content=lambda: b"#ROSBAG V2.0\n"),
    Entry("bag", "ros1_version_1_2.bag", "'#ROSBAG V1.2' and garbage", "2", content=lambda: b"#ROSBAG V1.2\n" + _rand(512, 10)),
    Entry("bag", "mcap_magic_garbage.mcap", "the MCAP magic followed by garbage", "2",
          content=lambda: b"\x89MCAP0\r\n" + _rand(1024, 11)),
    Entry("bag", "sqlite_magic_garbage.db3", "the SQLite header followed by garbage", "2",
          content=lambda: b"SQLite format 3\x00" + _rand(4080, 12)),
    # generated at test time
    Entry("bag", "ros2_valid", "a valid ROS 2 recording folder written by the product's writer (40 samples)", "valid: all 0",
          expect((0,)), generate=_gen("ros2_valid", base_bag)),
    Entry("bag", "ros1_valid.bag", "a valid ROS 1 bag (40 samples)", "valid: all 0", expect((0,)),
          generate=_gen("ros1_valid.bag", _ros1_bag)),
    Entry("bag", "mcap_valid.mcap", "a valid bare .mcap file", "valid: all 0", expect((0,)),
          generate=_gen("mcap_valid.mcap", _mcap_file(None))),
    Entry("bag", "db3_valid_alone.db3", "the product's .db3 without its folder", "0 (docs: .db3 files are read) or 2",
          _bag_read_any, generate=_gen("db3_valid_alone.db3", _bag_db3_alone)),
    Entry("bag", "sqlite_no_tables.db3", "an SQLite database without bag tables", "2",
          generate=_gen("sqlite_no_tables.db3", _bag_sqlite_no_tables)),
    Entry("bag", "ros1_truncated_half.bag", "a ROS 1 bag cut at half", "2", generate=_gen("ros1_truncated_half.bag",
                                                                                       lambda p: _truncate(_ros1_bag(p), 0.5))),
    Entry("bag", "ros1_header_only.bag", "a ROS 1 bag cut after its 4 KB header record", "2",
          generate=_gen("ros1_header_only.bag", lambda p: _truncate(_ros1_bag(p), 4096 + 13 + 8))),
    Entry("bag", "ros1_chunk_size_huge.bag", "a ROS 1 bag whose first chunk claims 2 GB", "2 at once",
          generate=_gen("ros1_chunk_size_huge.bag", _ros1_patched("chunk_size"))),
    Entry("bag", "ros1_header_len_huge.bag", "a ROS 1 bag whose chunk header claims 2 GB", "2 at once",
          generate=_gen("ros1_header_len_huge.bag", _ros1_patched("header_len"))),
    Entry("bag", "ros1_chunk_garbage.bag", "a ROS 1 bag with 64 bytes of 0xFF inside its chunk", "2",
          generate=_gen("ros1_chunk_garbage.bag", _ros1_patched("garbage"))),
    Entry("bag", "mcap_truncated.mcap", "a bare .mcap cut at 60% (no summary, no footer)", "0 (what is there) or 2",
          _bag_read_any, generate=_gen("mcap_truncated.mcap", _mcap_file(0.6))),
    Entry("bag", "mcap_folder_truncated", "a ROS 2 MCAP bag folder whose .mcap is cut at 60%", "0 or 2", _bag_read_any,
          generate=_gen("mcap_folder_truncated", _mcap_folder_truncated)),
    Entry("bag", "ros2_truncated_half", "a ROS 2 sqlite bag folder whose .db3 is cut at half", "2",
          generate=_gen("ros2_truncated_half", _bag_truncated_db3(0.5))),
    Entry("bag", "ros2_truncated_4096", "… whose .db3 keeps only its first page", "2",
          generate=_gen("ros2_truncated_4096", _bag_truncated_db3(4096))),
    Entry("bag", "ros2_truncated_100", "… whose .db3 keeps 100 bytes", "2",
          generate=_gen("ros2_truncated_100", _bag_truncated_db3(100))),
    Entry("bag", "ros2_db3_empty", "… whose .db3 is empty", "2", generate=_gen("ros2_db3_empty", _bag_truncated_db3(0.0))),
    Entry("bag", "ros2_killed_writer", "a recording whose writer was killed: .db3 + WAL, no metadata.yaml",
          "0 (committed samples read, noted) or 2 saying it is unfinished / how to recover", _bag_read_any,
          generate=_gen("ros2_killed_writer", _bag_killed_writer), mention=r"metadata|unfinish|unclosed|recover|crash|interrupt"),
    Entry("bag", "ros2_metadata_deleted", "a closed recording whose metadata.yaml was deleted",
          "0 or 2 saying metadata.yaml is missing", _bag_read_any,
          generate=_gen("ros2_metadata_deleted", _bag_metadata_deleted), mention=r"metadata|unfinish|unclosed|recover"),
    Entry("bag", "empty_folder", "an empty folder", "2", generate=_gen("empty_folder", lambda p: (p.mkdir(parents=True), p)[1])),
    Entry("bag", "fifo.bag", "a FIFO nobody writes to, named .bag (generated)", "2 at once, no hang",
          generate=_gen("fifo.bag", lambda p: (p.exists() or os.mkfifo(p), p)[1])),
    Entry("bag", "fifo.mcap", "a FIFO named .mcap (generated)", "2 at once, no hang",
          generate=_gen("fifo.mcap", lambda p: (p.exists() or os.mkfifo(p), p)[1])),
    Entry("bag", "dev_zero.bag", "a symlink to /dev/zero named .bag (generated)", "2 at once, no memory blow-up",
          generate=_gen("dev_zero.bag", lambda p: (p.is_symlink() or p.symlink_to("/dev/zero"), p)[1])),
    Entry("bag", "only_sidecar", "a folder with only kinteach.yaml", "2", generate=_gen("only_sidecar", _bag_only({"kinteach.yaml": _kinteach()}))),
    Entry("bag", "only_metadata", "a folder with only metadata.yaml", "2",
          generate=_gen("only_metadata", _bag_only({"metadata.yaml": _metadata().replace("rec.db3", "only_metadata.db3")}))),
    Entry("bag", "stamps_1ns_then_1000s", "20 samples 1 ns apart, then one 1000 s later (the product's writer)",
          "0 (gap noted) or 2, quickly and within memory", _bag_read_any, generate=_gen("stamps_1ns_then_1000s", _stamps_1ns_then_1000s)),
    Entry("bag", "stamps_all_equal", "20 samples with one time stamp", "2 (one distinct sample)",
          generate=_gen("stamps_all_equal", _stamps_equal)),
    Entry("bag", "stamps_descending", "40 samples written newest first", "0 (sorted, noted)", expect((0,)),
          generate=_gen("stamps_descending", _stamps_descending)),
    Entry("bag", "position_bitflip_2e125", "one recorded position's exponent bits flipped: -1.47 → about -2e125 rad",
          "info 0 or 2; import and learn 2 (a corrupt sample)", expect(info=(0, 2)),
          generate=_gen("position_bitflip_2e125", lambda p: _flip_position(base_bag(p), 0x660 << 52))),
    Entry("bag", "position_bitflip_nan", "one recorded position's exponent bit 62 flipped: NaN", "2",
          generate=_gen("position_bitflip_nan", lambda p: _flip_position(base_bag(p), 1 << 62))),
    Entry("bag", "single_message", "one /joint_states message", "2", generate=_gen("single_message", _single_message)),
    Entry("bag", "names_positions_mismatch", "6 joint names, 5 positions", "2",
          generate=_gen("names_positions_mismatch", lambda p: _joint_state_bag(p, [(s, n, q[:5]) for s, n, q in _ur_messages()]))),
    Entry("bag", "no_joints", "JointState messages with no names and no positions", "info 0 or 2; import/learn 2",
          expect(info=(0, 2)), generate=_gen("no_joints", lambda p: _joint_state_bag(p, [(s, [], []) for s, _, _ in _ur_messages()]))),
    Entry("bag", "duplicate_joint_names", "every message names shoulder_pan_joint six times", "info 0 or 2; import/learn 2",
          expect(info=(0, 2)), generate=_gen("duplicate_joint_names", lambda p: _joint_state_bag(p, _ur_messages(names=[UR[0]] * 6)))),
    Entry("bag", "joint_set_changes", "the second half of the messages names other joints", "2",
          generate=_gen("joint_set_changes", lambda p: _joint_state_bag(
              p, [(s, n if i < 20 else [f"j{k}" for k in range(6)], q) for i, (s, n, q) in enumerate(_ur_messages())]))),
    Entry("bag", "joint_topic_string", "/joint_states carries std_msgs/String", "info 0 or 2; import/learn 2",
          expect(info=(0, 2)), generate=_gen("joint_topic_string", lambda p: _joint_state_bag(p, _ur_messages(), "std_msgs/msg/String"))),
]

ENTRIES: list[Entry] = [*M, *S, *T, *RS, *C, *B]

# ----------------------------------------------------------------------------- names
#: Hostile recording/motion names. Expected codes per command (see COMMANDS["names"]):
#: import-rec-ws / import-motion-ws pass --name=NAME into a workspace (the product's name rules);
#: learn-out writes --out DIR/NAME.yaml; import-out writes --out DIR/NAME (a new bag folder).
_ok = expect((0,))
_too_long = expect((2,))


@dataclass(frozen=True)
class Name:
    id: str
    name: str
    about: str
    expected: Expect
    path_commands: bool = True  # False: not usable as a path component on the command line (NUL)

    def allowed(self, command: str) -> frozenset[int]:
        return self.expected.get(command, self.expected["*"])


#: The product's rule (kinteach_gui.core.files.check_name, docs/command-line.md): letters and digits of any
#: script, spaces and - _ . , ( ) + = @ ~ ^, beginning with a letter, a digit or '_', at most 100 characters
#: and 200 bytes — for workspace names and for the last part of every --out path alike.
_refused = expect((2,))
NAMES: list[Name] = [
    Name("question_mark", "a?b", "cuts the sqlite URI rosbags opens", _refused),
    Name("hash", "a#b", "cuts the sqlite URI rosbags opens", _refused),
    Name("star", "a*b", "a glob star", _refused),
    Name("space", "a b", "a space inside", _ok),
    Name("dash_rf", "-rf", "looks like an option", _refused),
    Name("tilde", "~user", "home-directory syntax", _refused),
    Name("dollar", "$HOME", "a shell variable", _refused),
    Name("backticks", "`id`", "command substitution (and not a YAML plain scalar: rosbags' metadata breaks)", _refused),
    Name("semicolon", "a;rm -rf b", "a command separator", _refused),
    Name("windows_reserved", "CON", "a Windows device name", _ok),
    Name("yaml_suffix", "name.yaml", "ends in .yaml", _ok),
    Name("ascii_255", "n" * 255, "255 ASCII bytes", _too_long),
    Name("ascii_300", "n" * 300, "300 ASCII bytes", _too_long),
    Name("utf8_254_127chars", "é" * 127, "127 characters, 254 bytes", _too_long),
    Name("utf8_255_85chars", "あ" * 85, "85 characters, 255 bytes: over the 200-byte limit", _too_long),
    Name("utf8_300_100chars", "あ" * 100, "100 characters (the product's limit), 300 bytes (over NAME_MAX)", _too_long),
    Name("dotdot", "..", "the parent folder", _refused),
    Name("dot", ".", "the folder itself", _refused),
    Name("slash", "/", "a lone slash", _refused),
    Name("a_slash_b", "a/b", "a path with a missing folder", _too_long),
    Name("traversal", "../escape", "climbs out of the workspace", expect((2,)), path_commands=False),
    Name("empty", "", "empty", _refused),
    Name("spaces_only", "   ", "only spaces", _refused),
    Name("tab", "\t", "a tab", _refused),
    Name("newline", "a\nb", "a newline inside", _refused),
    Name("carriage_return", "a\rb", "a carriage return inside", _refused),
    Name("ansi_escape", "\x1b[31mred", "an ANSI colour escape", _refused),
    Name("delete_char", "a\x7fb", "DEL (0x7f), a control character", _refused),
    Name("c1_next_line", "a\u0085b", "U+0085 NEXT LINE, a C1 control character", _refused),
    Name("rtl_override", "\u202egnp.exe", "U+202E RIGHT-TO-LEFT OVERRIDE (a format character)", _refused),
    Name("invalid_utf8", b"\xff\xfe".decode("utf-8", "surrogateescape"), "bytes 0xff 0xfe (not UTF-8), as a shell passes them",
         _refused),
    Name("nul", "a\x00b", "a NUL byte (only --name: no path can hold it)", expect((2,)), path_commands=False),
]


def names_txt() -> str:
    return "".join(json.dumps({"id": n.id, "name": n.name, "about": n.about}, ensure_ascii=True) + "\n" for n in NAMES)


def read_names(path: Path) -> list[dict]:
    return [json.loads(line) for line in path.read_text(encoding="utf-8").splitlines() if line.strip()]


# ------------------------------------------------------------------------- case list
@dataclass(frozen=True)
class Case:
    """One CLI invocation and its right answer."""

    id: str
    kind: str
    command: str
    allowed: frozenset[int]
    subject: str | None  # the hostile file or folder (its name must appear in a refusal)
    mention: str | None = None
    about: str = ""
    answer: str = ""


def case_id(kind: str, name: str, command: str) -> str:
    return f"{kind}/{name}::{command}"


def all_cases() -> list[Case]:
    """Every case, in a stable order (no files needed)."""
    cases = []
    for entry in ENTRIES:
        for command in COMMANDS[entry.kind]:
            cases.append(Case(case_id(entry.kind, entry.name, command), entry.kind, command, entry.allowed(command),
                              entry.name, entry.mention, entry.about, entry.answer))
    for name in NAMES:
        for command in COMMANDS["names"]:
            if command in ("learn-out", "import-out") and not name.path_commands:
                continue
            cases.append(Case(case_id("names", name.id, command), "names", command, name.allowed(command), None,
                              None, name.about, ""))
    return cases


def entry_path(entry: Entry, generated: Path) -> Path:
    """Where an entry's input is: in the corpus, or (generated entries) under ``generated``."""
    if entry.static:
        if entry.kind == "recording_sidecar":
            return generated / "recording_sidecar" / entry.name.replace("/", "--").removesuffix(".yaml") / SIDECAR_BAG
        return CORPUS / entry.kind / entry.name
    return generated / entry.kind / entry.name


def generate_inputs(generated: Path) -> dict[str, Path]:
    """Build every test-time input under ``generated``; returns entry key → input path, plus fixtures."""
    paths: dict[str, Path] = {}
    for entry in ENTRIES:
        key = f"{entry.kind}/{entry.name}"
        if entry.kind == "recording_sidecar" and entry.static:
            bag = base_bag(entry_path(entry, generated))
            target = bag / ("kinteach.yaml" if entry.name.startswith("kinteach/") else "metadata.yaml")
            data = (CORPUS / entry.kind / entry.name).read_bytes()
            target.write_bytes(data)
            paths[key] = bag
        elif entry.static:
            paths[key] = entry_path(entry, generated)
        else:
            folder = generated / entry.kind
            folder.mkdir(parents=True, exist_ok=True)
            paths[key] = entry.generate(folder)
    fixtures = generated / "fixtures"
    fixtures.mkdir(parents=True, exist_ok=True)
    paths["fixture/plan"] = CORPUS / "csv" / "valid.csv"
    paths["fixture/thesis"] = CORPUS / "thesis" / "valid_small.bag.yaml"
    return paths


def invocation(case: Case, paths: dict[str, Path], out: Path) -> dict:
    """The runner's spec of a case: argv, its own output folder, folders to watch, a follow-up read."""
    spec: dict = {"id": case.id, "out": str(out), "mkdirs": [], "followup": None, "subject": None}
    if case.kind == "names":
        name = next(n for n in NAMES if n.id == case.id.split("/", 1)[1].split("::")[0]).name
        plan, thesis = str(paths["fixture/plan"]), str(paths["fixture/thesis"])
        ws = out / "ws"
        if case.command in ("import-rec-ws", "import-motion-ws"):
            spec["mkdirs"] = [str(ws / f) for f in ("recordings", "motions", "scenes", "trash")]
            spec["argv"] = ["import", plan if case.command == "import-rec-ws" else thesis, "--workspace", str(ws), f"--name={name}"]
        elif case.command == "learn-out":
            target = f"{out}/{name}.yaml"
            spec["argv"] = ["learn", plan, "--out", target, f"--name={name}"]
            spec["followup"] = ["info", target]
        else:
            target = f"{out}/{name}"
            spec["argv"] = ["import", plan, "--out", target]
            spec["followup"] = ["info", target]
        return spec
    entry_name = case.id.split("::")[0].split("/", 1)[1]
    subject = str(paths[f"{case.kind}/{entry_name}"])
    spec["subject"] = subject
    if case.command == "info":
        spec["argv"] = ["info", subject]
    elif case.command == "import":
        target = str(out / ("x.yaml" if case.kind == "thesis" else "x"))
        spec["argv"] = ["import", subject, "--out", target]
        spec["followup"] = ["info", target]
    elif case.command == "learn":
        target = str(out / "m.yaml")
        spec["argv"] = ["learn", subject, "--out", target]
        spec["followup"] = ["info", target]
    elif case.command == "plan":
        target = str(out / "p.csv")
        spec["argv"] = ["plan", subject, "--out", target]
        spec["followup"] = ["check", target, "--robot", "ur5"]
    elif case.command == "check":
        spec["argv"] = ["check", subject, "--robot", "ur5"]
    elif case.command == "check-scene":
        spec["argv"] = ["check", str(paths["fixture/plan"]), "--robot", "ur5", "--scene", subject]
    else:
        raise ValueError(case.command)
    return spec


# ----------------------------------------------------------------------------- judging
MAX_SECONDS = 5.0
MAX_MESSAGE = 600
MAX_PEAK_MB = 500  # growth of the process's resident memory during one case

_INTERNAL = re.compile(r"\b(KeyError|TypeError|ValueError|IndexError|AttributeError|OverflowError|RecursionError|MemoryError|"
                       r"UnicodeDecodeError|ScannerError|ParserError|ConstructorError|struct\.error|DatabaseError|Errno \d+|"
                       r"object at 0x)\b")


def _first_line(text: str) -> str:
    return next((line for line in text.splitlines() if line.strip()), "")[:300]


def judge(case: Case, result: dict | None, subject: str | None = None) -> list[tuple[str, str]]:
    """The problems of one case's result: (cause, detail) pairs; empty when the answer is right.

    Causes: crash, hang, memory, traceback, wrong exit (silent accept when 0 was not allowed),
    unclear message, file left behind, unreadable output (a written file its own reader refuses).
    ``subject`` is the hostile path given on the command line: a refusal must name it.
    """
    if result is None:
        return [("not run", "the runner never reached this case")]
    if result.get("crashed"):
        return [("crash", f"the runner process died in this case (exit {result.get('returncode')}): "
                          f"{_first_line(result.get('stderr_tail', ''))}")]
    problems: list[tuple[str, str]] = []
    exc = result.get("exception") or ""
    if exc.startswith("MemoryError") or (result.get("peak_growth_mb") or 0) > MAX_PEAK_MB:
        problems.append(("memory", f"{exc or 'no exception'}; peak RSS growth {result.get('peak_growth_mb')} MB; "
                                   f"{'timed out; ' if result.get('timed_out') else ''}in: {result.get('stuck_in', '?')}"))
    elif result.get("timed_out"):
        problems.append(("hang", f"no answer after {MAX_SECONDS:.0f} s; stuck in: {result.get('stuck_in', '?')}"))
    elif exc or result.get("traceback"):
        problems.append(("traceback", exc or _first_line(result.get("stderr", ""))))
    elif result["seconds"] > MAX_SECONDS:
        problems.append(("hang", f"took {result['seconds']:.1f} s"))
    code = result["exit"]
    if not problems and code not in case.allowed:
        cause = "silent accept" if code == 0 else "wrong exit"
        problems.append((cause, f"exit {code}, expected {sorted(case.allowed)}; "
                                f"stdout: {_first_line(result.get('stdout', ''))!r}; stderr: {_first_line(result.get('stderr', ''))!r}"))
    stderr_lines = [line for line in result.get("stderr", "").splitlines() if line.strip()]
    if not problems:
        if code not in (0, 1):
            message = stderr_lines[0] if stderr_lines else ""
            if len(stderr_lines) != 1:
                problems.append(("unclear message", f"{len(stderr_lines)} stderr lines (one expected): {message[:200]!r}"))
            elif result.get("stderr_len", len(message)) > MAX_MESSAGE:
                problems.append(("unclear message", f"a {result.get('stderr_len')}-character message: {message[:160]!r}…"))
            elif subject and subject not in message and not (len(Path(subject).name) >= 6 and Path(subject).name in message):
                problems.append(("unclear message", f"does not name the file {Path(subject).name!r}: {message[:200]!r}"))
            elif case.mention and not re.search(case.mention, message, re.IGNORECASE):
                problems.append(("unclear message", f"does not say /{case.mention}/: {message[:200]!r}"))
            elif internal := _INTERNAL.search(message):
                problems.append(("unclear message", f"shows the internal text {internal.group(0)!r}: {message[:200]!r}"))
        elif stderr_lines:
            problems.append(("unclear message", f"exit {code} but stderr has {len(stderr_lines)} lines: {stderr_lines[0][:200]!r}"))
    left = result.get("left") or []
    if code not in (0, 1) and left:
        problems.append(("file left behind", f"after exit {code}: {', '.join(left[:5])}"))
    if any(Path(p).name.startswith("pwned") for p in left):
        problems.append(("code execution", "a YAML tag ran a command (file 'pwned' appeared)"))
    follow = result.get("followup")
    if code == 0 and follow is not None:
        want = (0, 1) if follow["argv"][0] == "check" else (0,)
        if follow.get("exit") not in want or follow.get("traceback") or follow.get("timed_out"):
            problems.append(("unreadable output", f"wrote a file its own reader refuses: `{' '.join(follow['argv'][:1])}` "
                                                  f"→ exit {follow.get('exit')}: {follow.get('exception') or _first_line(follow.get('stderr', ''))}"))
    return problems
