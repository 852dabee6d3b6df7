"""Hostile option values on the command line: exit 2 at once, one line saying the valid range, nothing written.

The values the review found allocating gigabytes, crashing the engine thread or never returning
(`plan --tau 1e9`, `--dt 1e-9`, `import --resample 1e-9`, `record --seed -1`, `execute --speed
1e-300`, `learn --k 1e300`), and their neighbours.
"""

from __future__ import annotations

import time
from pathlib import Path

import pytest

from kinteach_gui import cli

# (argv with {bag}, {motion}, {plan}, {out} placeholders, words the message must hold)
CASES = [
    ("plan {motion} --out {out}.csv --tau 1e5", "up to 3600"),
    ("plan {motion} --out {out}.csv --tau 1e9", "up to 3600"),
    ("plan {motion} --out {out}.csv --tau nan", "tau"),
    ("plan {motion} --out {out}.csv --dt 1e-9", "from 0.0001 to 1"),
    ("plan {motion} --out {out}.csv --dt 1e9", "from 0.0001 to 1"),
    ("plan {motion} --out {out}.csv --goal 1e300,0,0,0,0,0", "goal"),
    ("import {bag} --out {out}.csv --resample 1e-9", "from 0.0001 to 1"),
    ("import {bag} --out {out}.csv --resample inf", "from 0.0001 to 1"),
    ("learn {bag} --out {out}.yaml --k 1e300", "to 100000"),
    ("learn {bag} --out {out}.yaml --d -1", "D"),
    ("learn {bag} --out {out}.yaml --bases 100000000", "bases"),
    ("record --robot ur3 --demo curve --out {out} --seed -1", "between 0 and 2^32-1"),
    ("record --robot ur3 --demo curve --out {out} --seed 4294967296", "between 0 and 2^32-1"),
    ("record --robot ur3 --demo curve --out {out} --seconds 1e9", "between 0.5 and 600"),
    ("execute {plan} --robot ur3 --speed 1e-300", "[0.01, 1]"),
    ("execute {plan} --robot ur3 --speed 1e300", "[0.01, 1]"),
    ("execute {plan} --robot ur3 --speed nan", "[0.01, 1]"),
]


@pytest.fixture(scope="module")
def inputs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    folder = tmp_path_factory.mktemp("options")
    bag, motion, plan = folder / "demo", folder / "m.yaml", folder / "p.csv"
    assert cli.main(["record", "--robot", "ur3", "--demo", "curve", "--out", str(bag), "--seconds", "2"]) == 0
    assert cli.main(["learn", str(bag), "--out", str(motion)]) == 0
    assert cli.main(["plan", str(motion), "--out", str(plan)]) == 0
    return {"bag": bag, "motion": motion, "plan": plan}


@pytest.mark.parametrize(("command", "words"), CASES, ids=[c for c, _ in CASES])
def test_a_hostile_option_value_is_refused_at_once(command: str, words: str, inputs: dict[str, Path], tmp_path: Path,
                                                   capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "out"
    argv = command.format(out=out, **{k: str(v) for k, v in inputs.items()}).split()
    capsys.readouterr()
    started = time.monotonic()
    code = cli.main(argv)
    elapsed = time.monotonic() - started
    err = capsys.readouterr().err.strip()
    assert code == 2, err
    assert len(err.splitlines()) == 1 and words in err and "Traceback" not in err, err
    assert elapsed < 5.0, f"took {elapsed:.1f} s"
    assert list(tmp_path.iterdir()) == [], "a refused command left a file"


def test_the_inputs_are_accepted_with_sane_options(inputs: dict[str, Path], tmp_path: Path) -> None:
    """The refusals above are about the option values: the same commands with sane values succeed."""
    assert cli.main(["plan", str(inputs["motion"]), "--out", str(tmp_path / "p.csv"), "--tau", "5", "--dt", "0.01"]) == 0
    assert cli.main(["import", str(inputs["bag"]), "--out", str(tmp_path / "r.csv"), "--resample", "0.01"]) == 0
    assert cli.main(["learn", str(inputs["bag"]), "--out", str(tmp_path / "m.yaml"), "--k", "200", "--bases", "30"]) == 0
