"""Write ``tests/fuzz/corpus/`` (static hostile inputs, names.txt, README.md) from catalog.py.

    python -m tests.fuzz.make_corpus          # (re)write the corpus
    python -m tests.fuzz.make_corpus --check  # exit 1 if the corpus differs from the catalog

Every file stays under 50 KB; bigger or special inputs (bags, 200,000-character fields,
FIFOs, symlinks) are built at test time by catalog.generate_inputs.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from tests.fuzz.catalog import COMMANDS, CORPUS, ENTRIES, MESHES, NAMES, names_txt

LIMIT = 50_000


def corpus_files() -> dict[Path, bytes]:
    """Relative path → content of every corpus file."""
    files: dict[Path, bytes] = {}
    for entry in ENTRIES:
        if entry.static:
            data = entry.content()
            files[Path(entry.kind) / entry.name] = data.encode("utf-8", "surrogatepass") if isinstance(data, str) else data
    for name, make in MESHES.items():
        data = make()
        files[Path("scene") / "meshes" / name] = data.encode() if isinstance(data, str) else data
    files[Path("names.txt")] = names_txt().encode()
    files[Path("README.md")] = readme().encode()
    for path, data in files.items():
        assert len(data) < LIMIT, f"{path} is {len(data)} bytes; corpus files stay under {LIMIT}"
    return files


def _codes(entry, commands) -> str:
    parts = []
    for command in commands:
        codes = "/".join(str(c) for c in sorted(entry.allowed(command)))
        parts.append(f"{command} {codes}")
    return ", ".join(parts)


def readme() -> str:
    lines = [
        "# Hostile-input corpus",
        "",
        "Small hostile inputs for every kind of file `kinteach-cli` reads, used by",
        "`tests/fuzz/test_hostile_input.py` (which runs each through the commands that read its kind,",
        "in one process per worker, via `tests/fuzz/runner.py`). Generated from `tests/fuzz/catalog.py`",
        "by `python -m tests.fuzz.make_corpus`; edit the catalog, not these files.",
        "",
        "**The correct answer** for every case, unless its row says otherwise: exit code 2 (bad input,",
        "docs/command-line.md) with **one** line on stderr that names the file and says what is wrong,",
        "no traceback, within 5 s and 500 MB of memory, and nothing left in the output folder. Where a",
        "row lists 0 (or 1 for `check`), that answer is right too: the file is valid, or reading it",
        "anyway is as right as refusing it. A command that exits 0 must have written a file its own",
        "reader accepts (`info`, or `check` for a plan). `pwned` appearing anywhere means a YAML tag",
        "executed a command.",
        "",
        "Files marked *(generated)* are built at test time (bags written with the product's own",
        "writer and then damaged, files over 50 KB, FIFOs, symlinks); they are not in this folder.",
        "",
        "Run: `.venv/bin/python -m pytest tests/fuzz` (every case its own test, ~45 s on 2 cores), or",
        "`.venv/bin/python -m tests.fuzz.harness [--only ID-PART] [--json OUT]` for failures grouped by cause.",
        "",
        "Commands per kind:",
        "",
    ]
    for kind, commands in COMMANDS.items():
        lines.append(f"- `{kind}`: {', '.join(commands)}")
    lines += [
        "",
        "where `info FILE`, `import FILE --out DIR/x` (thesis: `DIR/x.yaml`), `learn FILE --out DIR/m.yaml`,",
        "`plan MOTION --out DIR/p.csv`, `check PLAN --robot ur5`, and `check-scene` is",
        "`check csv/valid.csv --robot ur5 --scene FILE`. `recording_sidecar/*` files replace the",
        "`kinteach.yaml` or `metadata.yaml` of a small valid bag folder `rec/` written at test time.",
        "",
    ]
    for kind in ("motion", "scene", "thesis", "recording_sidecar", "csv", "bag"):
        lines += [f"## {kind}/", "", "| case | what it is | correct answer | exit codes |", "|---|---|---|---|"]
        for entry in ENTRIES:
            if entry.kind == kind:
                mark = "" if entry.static else " *(generated)*"
                lines.append(f"| `{entry.name}`{mark} | {entry.about} | {entry.answer} | {_codes(entry, COMMANDS[kind])} |")
        lines.append("")
    lines += [
        "`scene/meshes/` holds the mesh files the scene cases point at: `cube.stl` (valid), `flat.stl`",
        "(4 coplanar vertices), `truncated.stl`, `count_huge.stl` (binary STL headers that lie), `nan.obj`,",
        "`huge.obj` (±1e300 m).",
        "",
        "## names.txt",
        "",
        "Hostile recording/motion names, one JSON object per line (`id`, `name`, `about`; JSON so that",
        "control characters survive). Each is tried as `import csv/valid.csv --workspace WS --name=NAME`",
        "(import-rec-ws), `import thesis/valid_small.bag.yaml --workspace WS --name=NAME` (import-motion-ws),",
        "`learn csv/valid.csv --out DIR/NAME.yaml --name=NAME` (learn-out) and",
        "`import csv/valid.csv --out DIR/NAME` (import-out).",
        "",
        "| id | what it is | exit codes |",
        "|---|---|---|",
    ]
    for name in NAMES:
        commands = COMMANDS["names"] if name.path_commands else COMMANDS["names"][:2]
        codes = ", ".join(f"{c} {'/'.join(map(str, sorted(name.allowed(c))))}" for c in commands)
        lines.append(f"| `{name.id}` | {name.about} | {codes} |")
    lines += [
        "",
        "Workspace names follow the product's rule (at most 100 characters, no leading '.', no '/', '\\\\'",
        "or control characters — DEL and C1 controls included); a name that passes must still fit the",
        "file system (255 bytes, including the `.db3`/`.writing` names made from it), or be refused",
        "with exit 2. An explicitly empty `--name=` is refused, not replaced by the file's name.",
        "",
    ]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="only compare; exit 1 on a difference")
    args = parser.parse_args(argv)
    files = corpus_files()
    differ = [p for p, data in files.items() if not (CORPUS / p).exists() or (CORPUS / p).read_bytes() != data]
    extra = [p.relative_to(CORPUS) for p in CORPUS.rglob("*") if p.is_file() and p.relative_to(CORPUS) not in files]
    if args.check:
        for p in differ:
            print(f"differs or missing: {p}")
        for p in extra:
            print(f"not in the catalog: {p}")
        return 1 if differ or extra else 0
    for p in extra:
        (CORPUS / p).unlink()
    for p in differ:
        (CORPUS / p).parent.mkdir(parents=True, exist_ok=True)
        (CORPUS / p).write_bytes(files[p])
    print(f"{len(files)} corpus files, {len(differ)} written, {len(extra)} removed")
    return 0


if __name__ == "__main__":
    sys.exit(main())
