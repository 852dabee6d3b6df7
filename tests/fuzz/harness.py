"""Drive runner.py: build the inputs and specs, run them in a few worker processes, judge.

    python -m tests.fuzz.harness [--json RESULTS.json] [--workers N] [--only SUBSTRING]

prints every failing case grouped by cause (the same judgement the pytest cases make).
A worker that dies inside a case (segfault, hard hang, out of memory in C) is restarted
after it, and that case is reported as a crash.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from collections import defaultdict
from pathlib import Path

from tests.fuzz.catalog import Case, all_cases, generate_inputs, invocation, judge

RUNNER = Path(__file__).with_name("runner.py")
REPO = Path(__file__).resolve().parents[2]
#: Past this, every worker is ended and unfinished cases are reported as not run. A net for a stuck worker
#: only (each case has its own 5 s alarm and 15 s hard limit): the corpus takes ~40 s on 2 idle cores and
#: 2-3 times that at a load of 4.
DEADLINE_S = 600.0


def worker_env(scratch: Path) -> dict[str, str]:
    env = dict(os.environ)
    for name in ("XDG_CONFIG_HOME", "XDG_DATA_HOME", "XDG_STATE_HOME", "XDG_CACHE_HOME"):
        env.setdefault(name, str(scratch / "home" / name.lower()))
    env.update(PYTHONIOENCODING="utf-8", PYTHONDONTWRITEBYTECODE="1", PYTHONPATH=os.pathsep.join(
        p for p in (str(REPO), env.get("PYTHONPATH", "")) if p), OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1",
               MKL_NUM_THREADS="1", QT_QPA_PLATFORM="offscreen")
    env.pop("PYTHONFAULTHANDLER", None)
    return env


class _Worker:
    """One runner process working through its share of the specs; restarted after a crash."""

    def __init__(self, index: int, specs: list[dict], scratch: Path, env: dict[str, str], timeout: int) -> None:
        self.index, self.pending, self.scratch, self.env, self.timeout = index, list(specs), scratch, env, timeout
        self.results: dict[str, dict] = {}
        self.round = 0
        self.proc: subprocess.Popen | None = None
        self._start()

    def _start(self) -> None:
        self.round += 1
        tag = f"w{self.index}-{self.round}"
        cases = self.scratch / f"cases-{tag}.json"
        cases.write_text(json.dumps(self.pending), encoding="utf-8")
        self.out_path, self.err_path = self.scratch / f"out-{tag}.jsonl", self.scratch / f"err-{tag}.txt"
        with open(self.out_path, "wb") as out, open(self.err_path, "wb") as err:
            self.proc = subprocess.Popen([sys.executable, str(RUNNER), str(cases), "--timeout", str(self.timeout)],
                                         stdout=out, stderr=err, stdin=subprocess.DEVNULL, env=self.env, cwd=self.scratch)

    def poll(self) -> bool:
        """Harvest a finished process (restart it if cases remain); True while work goes on."""
        if self.proc is None:
            return False
        if self.proc.poll() is None:
            return True
        self._harvest(self.proc.returncode)
        if self.pending:
            self._start()
            return True
        self.proc = None
        return False

    def _harvest(self, returncode: int | None, why: str = "") -> None:
        started = None
        for line in self.out_path.read_text(encoding="utf-8", errors="replace").splitlines():
            try:
                event = json.loads(line)
            except ValueError:
                continue
            if event.get("event") == "start":
                started = event["id"]
            elif event.get("event") == "result":
                self.results[event["id"]] = event
                started = None
        if started is not None and started not in self.results:
            tail = self.err_path.read_text(encoding="utf-8", errors="replace")[-3000:]
            self.results[started] = {"id": started, "crashed": True, "returncode": returncode,
                                     "stderr_tail": (why + "\n" + tail).strip()}
        elif self.pending and returncode not in (0, None) and not why:
            # died before starting any case: every remaining case would fail the same way
            tail = self.err_path.read_text(encoding="utf-8", errors="replace")[-3000:]
            first = self.pending[0]["id"]
            self.results.setdefault(first, {"id": first, "crashed": True, "returncode": returncode, "stderr_tail": tail})
        self.pending = [s for s in self.pending if s["id"] not in self.results]

    def kill(self, why: str) -> None:
        if self.proc is not None and self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait()
            self._harvest(self.proc.returncode, why)
        self.proc = None


def run_all(specs: list[dict], scratch: Path, workers: int | None = None, timeout: int = 5,
            deadline_s: float = DEADLINE_S) -> dict[str, dict]:
    """Run ``specs`` through runner.py in ``workers`` processes; case id → result (None if not run)."""
    workers = workers or max(2, min(4, os.cpu_count() or 2))
    env = worker_env(scratch)
    shares = [specs[i::workers] for i in range(workers)]
    pool = [_Worker(i, share, scratch, env, timeout) for i, share in enumerate(shares) if share]
    end = time.monotonic() + deadline_s
    while any(w.poll() for w in pool):
        if time.monotonic() > end:
            for w in pool:
                w.kill(f"the whole run passed its {deadline_s:.0f} s deadline")
            break
        time.sleep(0.05)
    results: dict[str, dict] = {}
    for w in pool:
        results.update(w.results)
    return results


def prepare(scratch: Path, only: str | None = None, ids: set[str] | None = None) -> tuple[list[Case], list[dict]]:
    """Generate inputs under ``scratch`` and build the specs of every case (or those whose id contains
    ``only``, or is in ``ids``)."""
    paths = generate_inputs(scratch / "inputs")
    cases = [c for c in all_cases() if (only is None or only in c.id) and (ids is None or c.id in ids)]
    specs = []
    for i, case in enumerate(cases):
        specs.append(invocation(case, paths, scratch / "out" / f"{i:04d}"))
    return cases, specs


def summarize(cases: list[Case], specs: list[dict], results: dict[str, dict]) -> str:
    by_cause: dict[str, list[str]] = defaultdict(list)
    failing = 0
    for case, spec in zip(cases, specs, strict=True):
        result = results.get(case.id)
        problems = judge(case, result, spec.get("subject"))
        if problems:
            failing += 1
        for cause, detail in problems:
            by_cause[cause].append(f"  {case.id}: {detail}")
    lines = [f"{len(cases)} cases, {failing} failing"]
    for cause in sorted(by_cause, key=lambda c: -len(by_cause[c])):
        lines.append(f"\n== {cause} ({len(by_cause[cause])})")
        lines += by_cause[cause]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", type=Path, help="also write every result here")
    parser.add_argument("--workers", type=int)
    parser.add_argument("--only", help="only cases whose id contains this")
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="kinteach-fuzz-") as scratch_name:
        scratch = Path(scratch_name)
        for name in ("XDG_CONFIG_HOME", "XDG_DATA_HOME", "XDG_STATE_HOME"):
            os.environ.setdefault(name, str(scratch / "home" / name.lower()))
        started = time.monotonic()
        cases, specs = prepare(scratch, args.only)
        prepared = time.monotonic()
        results = run_all(specs, scratch, args.workers)
        print(summarize(cases, specs, results))
        print(f"\n(inputs {prepared - started:.1f} s, run {time.monotonic() - prepared:.1f} s)")
        if args.json:
            args.json.write_text(json.dumps({c.id: results.get(c.id) for c in cases}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
