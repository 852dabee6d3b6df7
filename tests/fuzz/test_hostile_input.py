"""Hostile input through the command line and the readers: a clear refusal (exit 2), never a crash.

Part 1 runs every case of catalog.py (corpus × the commands that read that kind of file, plus
hostile names) through ``runner.py``: one process per worker (two on a 2-core machine), one
``kinteach_gui.cli.main`` call per case, each under a 5 s alarm and the process under a 2 GB
address-space limit. Each case is its own test, judged by `catalog.judge`: the exit code the
catalog allows (2 unless the entry says the input is valid), one line on stderr that names the
file, no traceback, under 5 s and 500 MB (growth of resident memory), nothing left behind after
a refusal, and a written file its own reader accepts.

Part 2 feeds generated YAML-ish and CSV-ish texts to the readers in this process (load_motion,
load_scene, read_plan_csv, and load_demonstration for CSV recordings): they may return or raise
`InputError`, nothing else. About 200 examples, a few seconds.
"""

from __future__ import annotations

import atexit
import json
import math
import os
import shutil
import tempfile
from pathlib import Path

import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from kinteach_gui.core.errors import InputError
from kinteach_gui.robot.scene import load_scene
from kinteach_gui.storage.demonstration import load_demonstration
from kinteach_gui.storage.joint_csv import read_plan_csv
from kinteach_gui.storage.motion_file import load_motion
from tests.fuzz import make_corpus
from tests.fuzz.catalog import CORPUS, UR, Case, all_cases, judge, motion_dict, scene_dict
from tests.fuzz.harness import prepare, run_all

CASES: dict[str, Case] = {case.id: case for case in all_cases()}


@pytest.fixture(scope="session")
def hostile_run(request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory) -> tuple[dict[str, dict], dict[str, dict]]:
    """The selected cases, run once for the session (all of them in ~45 s): (specs by id, results by id)."""
    selected = {item.callspec.params["case_id"] for item in request.session.items
                if hasattr(item, "callspec") and "case_id" in item.callspec.params}
    scratch = tmp_path_factory.mktemp("fuzz")
    cases, specs = prepare(scratch, ids=selected)
    results = run_all(specs, scratch)
    if os.environ.get("KINTEACH_FUZZ_RESULTS"):  # for a report: every result as JSON
        Path(os.environ["KINTEACH_FUZZ_RESULTS"]).write_text(json.dumps(results, indent=1))
    return {s["id"]: s for s in specs}, results


def test_the_corpus_is_what_the_catalog_says() -> None:
    """The files under corpus/ are exactly those make_corpus writes (edit catalog.py, then run it)."""
    files = make_corpus.corpus_files()
    on_disk = {p.relative_to(CORPUS) for p in CORPUS.rglob("*") if p.is_file()}
    assert on_disk == set(files), "run `python -m tests.fuzz.make_corpus`"
    stale = [str(p) for p, data in files.items() if (CORPUS / p).read_bytes() != data]
    assert not stale, f"stale corpus files (run `python -m tests.fuzz.make_corpus`): {stale}"
    big = [str(p) for p in on_disk if (CORPUS / p).stat().st_size >= make_corpus.LIMIT]
    assert not big, f"corpus files must stay under 50 KB: {big}"


@pytest.mark.parametrize("case_id", list(CASES))
def test_hostile_input(case_id: str, hostile_run) -> None:
    specs, results = hostile_run
    case, spec = CASES[case_id], specs[case_id]
    result = results.get(case_id)
    problems = judge(case, result, spec.get("subject"))
    if problems:
        lines = [f"{cause}: {detail}" for cause, detail in problems]
        lines.append(f"argv: kinteach-cli {' '.join(spec['argv'])}")
        lines.append(f"right answer: exit {sorted(case.allowed)} — {case.answer or case.about}")
        if result and result.get("traceback_text"):
            lines.append(result["traceback_text"])
        pytest.fail("\n".join(lines), pytrace=False)


# ------------------------------------------------------------------ part 2: in-process readers
FUZZ = settings(max_examples=40, deadline=None, database=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
_SCRATCH = Path(tempfile.mkdtemp(prefix="kinteach-fuzz-readers-"))
atexit.register(shutil.rmtree, _SCRATCH, ignore_errors=True)

_HOSTILE_VALUES = st.one_of(
    st.none(), st.booleans(), st.integers(-10**40, 10**40), st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([0, -1, 1e300, -1e300, 1e-300, 5e-324, 1e308, 100000000, 2**63, "", "x" * 300, "1e8", ".nan"]),
    st.text(max_size=20), st.lists(st.floats(allow_nan=True, allow_infinity=True), max_size=8),
    st.lists(st.lists(st.floats(-1e3, 1e3), max_size=6), max_size=7), st.dictionaries(st.text(max_size=5), st.integers(), max_size=3),
)


def _paths(data, prefix=()) -> list[tuple]:
    """Every place in a nested document (keys and list indices)."""
    out = [prefix] if prefix else []
    if isinstance(data, dict):
        for k, v in data.items():
            out += _paths(v, (*prefix, k))
    elif isinstance(data, list):
        for i, v in enumerate(data):
            out += _paths(v, (*prefix, i))
    return out


@st.composite
def _mutated(draw, base: dict) -> str:
    """YAML text of ``base`` with up to three places replaced, deleted or added, then maybe damaged as text."""
    data = json.loads(json.dumps(base))
    for _ in range(draw(st.integers(1, 3))):
        places = _paths(data)
        if not places:
            break
        place = draw(st.sampled_from(places))
        *parent_path, last = place
        parent = data
        for key in parent_path:
            parent = parent[key]
        action = draw(st.sampled_from(["replace", "replace", "delete", "add"]))
        if action == "delete":
            del parent[last]
        elif action == "add" and isinstance(parent, dict):
            parent[draw(st.text(min_size=1, max_size=8))] = draw(_HOSTILE_VALUES)
        else:
            parent[last] = draw(_HOSTILE_VALUES)
    text = yaml.safe_dump(data, sort_keys=False, default_flow_style=None, allow_unicode=True)
    damage = draw(st.sampled_from(["none", "none", "truncate", "insert"]))
    if damage == "truncate":
        text = text[: draw(st.integers(0, len(text)))]
    elif damage == "insert":
        at = draw(st.integers(0, len(text)))
        text = text[:at] + draw(st.text(alphabet="{}[]&*!|>-:?#,'\"\n\t %@`\\\x00\ufeff", max_size=6)) + text[at:]
    return text


def _read(loader, suffix: str, text: str) -> None:
    path = _SCRATCH / f"case{suffix}"
    path.write_bytes(text.encode("utf-8", "surrogatepass"))
    try:
        loader(path)
    except InputError:
        pass


@FUZZ
@given(_mutated(motion_dict()))
def test_motion_reader_on_damaged_motions(text: str) -> None:
    _read(load_motion, ".yaml", text)


@FUZZ
@given(_mutated({**scene_dict(), "workspace": {"type": "box", "min": [-1, -1, 0], "max": [1, 1, 1]}}))
def test_scene_reader_on_damaged_scenes(text: str) -> None:
    _read(load_scene, ".yaml", text)


_YAML_TOKENS = [*"{}[]&*!|>-:?#,'\"\n\t ab01.eE+_", "!!python/object/apply:os.system ", "&a ", "*a ", "<<: ", "!!binary ",
                "1e8", "9" * 40, ".nan", "kind: kinteach-motion\n", "schema_version: 1\n", "- ", "  "]
_YAML_ISH = st.lists(st.sampled_from(_YAML_TOKENS), max_size=120).map("".join)


@settings(FUZZ, max_examples=30)
@given(_YAML_ISH, st.sampled_from([load_motion, load_scene]))
def test_yaml_readers_on_yaml_ish_text(text: str, loader) -> None:
    _read(loader, ".yaml", text)


_CELLS = st.one_of(
    st.floats(-10, 10).map(repr),
    st.sampled_from(["nan", "inf", "-inf", "1e308", "1e309", "-1e308", "1e-320", "", " ", "-0", "1_000", "0x10", '"1.0"',
                     "1e12", "1e300", "  2.5  ", "١٢", "\x00", "t", '"', "1,5"]),
    st.text(max_size=4),
)
_NAMES = st.one_of(st.sampled_from(UR), st.sampled_from(["", " ", "t", '"a,b"', "x" * 300, "\ufeff" + UR[0]]))


@st.composite
def _csv_ish(draw) -> str:
    names = draw(st.lists(_NAMES, min_size=0, max_size=7))
    header = draw(st.sampled_from(["t", "t", "time", "", "\ufefft"]))
    width = len(names) + 1
    rows = draw(st.lists(st.lists(_CELLS, min_size=max(width - 1, 0), max_size=width + 1), max_size=6))
    ordered = draw(st.booleans())
    lines = [",".join([header, *names])]
    for i, row in enumerate(rows):
        time = repr(i * 0.1) if ordered else draw(_CELLS)
        lines.append(",".join([time, *row[: width - 1]] if draw(st.booleans()) else [time, *row]))
    newline = draw(st.sampled_from(["\n", "\r\n", "\r"]))
    return ("\ufeff" if draw(st.booleans()) else "") + newline.join(lines) + draw(st.sampled_from(["", newline]))


@settings(FUZZ, max_examples=40)
@given(_csv_ish())
@pytest.mark.parametrize("reader", [read_plan_csv, load_demonstration], ids=["read_plan_csv", "load_demonstration"])
def test_csv_readers_on_csv_ish_text(reader, text: str) -> None:
    _read(reader, ".csv", text)


def test_the_reader_tests_are_not_vacuous() -> None:
    """The generated documents start from files the readers accept."""
    path = _SCRATCH / "valid.yaml"
    path.write_text(yaml.safe_dump(motion_dict()))
    assert load_motion(path).name == "fuzz base"
    path.write_text(yaml.safe_dump(scene_dict()))
    assert load_scene(path).name == "fuzz cell"
    plan = read_plan_csv(CORPUS / "csv" / "valid.csv")
    assert len(plan.times) == 21 and math.isclose(plan.duration, 2.0)
