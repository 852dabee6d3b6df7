#!/usr/bin/env python3
"""Run many ``kinteach-cli`` invocations in ONE process and print one JSON line per case.

    python tests/fuzz/runner.py CASES.json [--timeout 5] [--hard-timeout 15] [--memory-mb 2048] [--tracemalloc]

CASES.json is a list of ``{"id", "argv", "out", "mkdirs"?, "followup"?}``. For every case the
runner creates ``out`` (and ``mkdirs``), changes into ``out``, and calls
``kinteach_gui.cli.main(argv)`` with file descriptors 1 and 2 captured, under
``signal.alarm(timeout)``. ``followup`` (an argv) runs after a case that exited 0, to read
back what it wrote. The whole process runs under ``RLIMIT_AS`` = ``--memory-mb``.

Output on the original stdout, one JSON object per line:

- ``{"event": "start", "id": ...}`` before each case (so a caller can tell which case a crash
  or hard hang happened in);
- ``{"event": "result", "id", "argv", "exit", "stdout", "stderr", "stderr_len", "seconds",
  "timed_out", "stuck_in", "exception", "traceback", "traceback_text", "peak_rss_mb",
  "peak_growth_mb", "traced_peak_mb", "left", "followup"}``.

``exit`` is what ``main`` returned, argparse's ``SystemExit`` code, or 1 for an exception
that escaped ``main`` (as Python would exit). ``left`` lists paths that appeared in ``out``
(relative). A case still running after ``--hard-timeout`` (stuck in C code where the alarm
cannot interrupt it) ends the process via faulthandler; the caller restarts from the next case.
"""

from __future__ import annotations

import argparse
import faulthandler
import gc
import json
import os
import resource
import signal
import sys
import tempfile
import time
import traceback
import warnings
from pathlib import Path

STDOUT_KEEP = 2000
STDERR_KEEP = 4000


class CaseTimeout(BaseException):
    """Raised by SIGALRM inside the case (BaseException: product code catching Exception cannot swallow it)."""


def _status_kb(key: str) -> int | None:
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith(key + ":"):
                return int(line.split()[1])
    except OSError:
        pass
    return None


def _reset_peak_rss() -> bool:
    """Reset the kernel's resident-set high-water mark (VmHWM) of this process."""
    try:
        with open("/proc/self/clear_refs", "w") as f:
            f.write("5")
        return True
    except OSError:
        return False


def _snapshot(folder: Path) -> set[str]:
    out = set()
    for root, dirs, files in os.walk(folder):
        for name in dirs + files:
            out.add(os.path.relpath(os.path.join(root, name), folder))
    return out


class Capture:
    """File descriptors 1 and 2 redirected into temporary files (C libraries' output included)."""

    def __enter__(self) -> Capture:
        sys.stdout.flush()
        sys.stderr.flush()
        self.files = [tempfile.TemporaryFile(), tempfile.TemporaryFile()]
        self.saved = [os.dup(1), os.dup(2)]
        os.dup2(self.files[0].fileno(), 1)
        os.dup2(self.files[1].fileno(), 2)
        return self

    def __exit__(self, *exc) -> None:
        try:
            sys.stdout.flush()
            sys.stderr.flush()
        except Exception:  # noqa: BLE001 - a broken stream must not lose the result
            pass
        os.dup2(self.saved[0], 1)
        os.dup2(self.saved[1], 2)
        for fd in self.saved:
            os.close(fd)
        self.text = []
        for f in self.files:
            f.seek(0)
            self.text.append(f.read().decode("utf-8", "replace"))
            f.close()


def _stuck_in(tb) -> str:
    """The innermost frame of a traceback inside kinteach_gui (or the innermost overall)."""
    frames = traceback.extract_tb(tb)
    ours = [f for f in frames if "kinteach_gui" in f.filename]
    frame = (ours or frames or [None])[-1]
    if frame is None:
        return "?"
    inner = frames[-1]
    where = f"{Path(frame.filename).name}:{frame.lineno} {frame.name}"
    if inner is not frame:
        where += f" → {Path(inner.filename).name}:{inner.lineno} {inner.name}"
    return where


def run_one(cli_main, argv: list[str], timeout: int) -> dict:
    """One call of ``cli_main(argv)``, captured and timed."""
    result: dict = {"argv": argv, "exception": None, "traceback": False, "traceback_text": "", "timed_out": False,
                    "stuck_in": None}
    started = time.perf_counter()
    with Capture() as cap:
        try:
            try:
                signal.alarm(timeout)
                code = cli_main(list(argv))
            finally:
                # Disarmed before any handler below runs: the one-shot alarm either fired already
                # (then CaseTimeout is what propagates from here) or never will.
                signal.alarm(0)
            result["exit"] = int(code) if code is not None else 0
        except CaseTimeout as exc:
            context = exc.__context__
            result.update(exit=None, timed_out=True, stuck_in=_stuck_in(exc.__traceback__))
            if context is not None:  # the case was already failing when the time ran out
                result["exception"] = f"{type(context).__name__}: {(str(context).splitlines() or [''])[0][:300]}"
                result["stuck_in"] = _stuck_in(context.__traceback__)
            del exc, context
        except SystemExit as exc:
            result["exit"] = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
        except BaseException as exc:  # noqa: BLE001 - an escaped exception is what we are looking for
            text = "".join(traceback.format_exception(type(exc), exc, exc.__traceback__))
            first = (str(exc).splitlines() or [""])[0][:300]
            result.update(exit=1, exception=f"{type(exc).__name__}: {first}", traceback=True,
                          traceback_text="\n".join(text.splitlines()[-25:]), stuck_in=_stuck_in(exc.__traceback__))
            del exc
    result["seconds"] = round(time.perf_counter() - started, 4)
    stdout, stderr = cap.text
    result.update(stdout=stdout[:STDOUT_KEEP], stdout_len=len(stdout), stderr=stderr[:STDERR_KEEP], stderr_len=len(stderr))
    if "Traceback (most recent call last)" in stderr:
        result["traceback"] = True
    return result


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description="run kinteach-cli cases in one process")
    parser.add_argument("cases", type=Path)
    parser.add_argument("--timeout", type=int, default=5, help="seconds per case (signal.alarm)")
    parser.add_argument("--hard-timeout", type=float, default=15.0, help="end the process after this many seconds in one case")
    parser.add_argument("--memory-mb", type=int, default=2048, help="RLIMIT_AS of the process")
    parser.add_argument("--tracemalloc", action="store_true", help="also measure each case's peak of Python allocations")
    args = parser.parse_args(argv)

    out_fd = os.dup(1)  # results go here; fd 1 itself is captured per case
    hard_err = os.fdopen(os.dup(2), "w")

    def emit(obj: dict) -> None:
        os.write(out_fd, (json.dumps(obj, ensure_ascii=True) + "\n").encode())

    limit = args.memory_mb << 20
    resource.setrlimit(resource.RLIMIT_AS, (limit, limit))
    sys.stdout.reconfigure(encoding="utf-8", errors="strict")  # as a UTF-8 terminal: unprintable text is an error
    sys.stderr.reconfigure(encoding="utf-8", errors="backslashreplace")
    warnings.simplefilter("always")  # every case shows its warnings, as a fresh process would

    import kinteach_gui.cli as cli  # once for all cases

    for module in ("info", "import_file", "learn", "plan", "check"):  # import cost is not a case's time
        __import__(f"kinteach_gui.commands.{module}")

    def on_alarm(signum, frame):
        raise CaseTimeout(f"no answer within {args.timeout} s")

    signal.signal(signal.SIGALRM, on_alarm)
    if args.tracemalloc:
        import tracemalloc

        tracemalloc.start()
    home = Path.cwd()
    cases = json.loads(args.cases.read_text(encoding="utf-8"))
    for case in cases:
        emit({"event": "start", "id": case["id"]})
        out = Path(case["out"])
        out.mkdir(parents=True, exist_ok=True)
        for folder in case.get("mkdirs") or []:
            Path(folder).mkdir(parents=True, exist_ok=True)
        before = _snapshot(out)
        os.chdir(out)
        gc.collect()
        rss_before = _status_kb("VmRSS") or 0
        reset = _reset_peak_rss()
        if args.tracemalloc:
            tracemalloc.reset_peak()
        faulthandler.dump_traceback_later(args.hard_timeout, exit=True, file=hard_err)
        try:
            result = run_one(cli.main, case["argv"], args.timeout)
        finally:
            faulthandler.cancel_dump_traceback_later()
        peak = _status_kb("VmHWM") if reset else None
        result["peak_rss_mb"] = round(peak / 1024, 1) if peak else None
        result["peak_growth_mb"] = round((peak - rss_before) / 1024, 1) if peak else None
        result["maxrss_mb"] = round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024, 1)
        if args.tracemalloc:
            result["traced_peak_mb"] = round(tracemalloc.get_traced_memory()[1] / 2**20, 1)
        result["left"] = sorted(_snapshot(out) - before)[:50]
        result["followup"] = None
        if result.get("exit") == 0 and case.get("followup"):
            faulthandler.dump_traceback_later(args.hard_timeout, exit=True, file=hard_err)
            try:
                follow = run_one(cli.main, case["followup"], args.timeout)
            finally:
                faulthandler.cancel_dump_traceback_later()
            result["followup"] = {k: follow.get(k) for k in ("argv", "exit", "exception", "traceback", "timed_out", "seconds")}
            result["followup"]["stderr"] = follow["stderr"][:500]
        os.chdir(home)
        emit({"event": "result", "id": case["id"], **result})
        gc.collect()
    return 0


if __name__ == "__main__":
    sys.exit(main())
