"""Recording bags: round trip, metadata, and what a SIGKILL in the middle of recording leaves."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

from kinteach_gui import cli
from kinteach_gui.core.errors import InputError
from kinteach_gui.storage.demonstration import load_demonstration
from kinteach_gui.storage.recording import RecordingInfo, RecordingWriter
from kinteach_gui.storage.workspace import Workspace
from tests.storage.helpers import UR

INFO = RecordingInfo("ur5", UR, 500.0, scene="default", notes="first try")


def test_round_trip_of_joints_pose_and_wrench(tmp_path: Path) -> None:
    n = 1000
    q = np.sin(np.outer(np.arange(n) * 0.002, np.arange(1, 7)))
    pose = np.column_stack([q[:, :3], np.ones(n), np.zeros((n, 3))])
    wrench = np.cos(np.outer(np.arange(n) * 0.002, np.arange(1, 7))) * 10
    with RecordingWriter(tmp_path / "demo", INFO) as writer:
        for i in range(n):
            writer.write_sample(5_000_000_000 + i * 2_000_000, q[i], q[i] * 2, None, pose[i], wrench[i])
    demo = load_demonstration(tmp_path / "demo")
    assert demo.joint_names == UR and demo.robot == "ur5"
    np.testing.assert_allclose(demo.positions, q)
    np.testing.assert_allclose(demo.tcp_pose, pose)
    np.testing.assert_allclose(demo.wrench, wrench)
    np.testing.assert_allclose(demo.times, np.arange(n) * 0.002, atol=1e-12)
    metadata = yaml.safe_load((tmp_path / "demo" / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert metadata["custom_data"]["kinteach.robot"] == "ur5"
    assert metadata["message_count"] == 3 * n
    sidecar = yaml.safe_load((tmp_path / "demo" / "kinteach.yaml").read_text())
    assert sidecar["notes"] == "first try" and sidecar["joint_names"] == list(UR)


def test_an_existing_recording_is_never_overwritten(tmp_path: Path) -> None:
    (tmp_path / "demo").mkdir()
    with pytest.raises(InputError, match="a recording named 'demo' already exists"):
        RecordingWriter(tmp_path / "demo", INFO)


CHILD = """
import sys, time
import numpy as np
from pathlib import Path
from kinteach_gui.storage.recording import RecordingInfo, RecordingWriter
names = tuple(sys.argv[2].split(","))
writer = RecordingWriter(Path(sys.argv[1]), RecordingInfo("ur5", names, 500.0))
start = time.time()
print(time.time_ns(), flush=True)
i = 0
while True:  # paced at 500 Hz, stamped with the wall clock, until killed
    target = start + i * 0.002
    delay = target - time.time()
    if delay > 0:
        time.sleep(delay)
    writer.write_sample(time.time_ns(), np.full(6, i * 1e-3), tcp_pose=np.array([0, 0, 0, 1, 0, 0, 0.0]), wrench=np.zeros(6))
    # Slots missed while descheduled (a loaded machine) are skipped, as a robot's cycles are: catching up would
    # write a burst stamped microseconds apart, which the reader rightly calls damaged stamps.
    i = max(i + 1, int((time.time() - start) / 0.002) + 1)
"""


@pytest.mark.slow
def test_sigkill_while_recording_loses_at_most_a_third_of_a_second(tmp_path: Path, capsys) -> None:
    rng = np.random.default_rng(11)
    workspace = Workspace(tmp_path / "ws")
    keeper = workspace.new_recording_path("already there")
    with RecordingWriter(keeper, INFO) as writer:
        writer.write_sample(0, np.zeros(6))
        writer.write_sample(2_000_000, np.ones(6))
    env = dict(os.environ, PYTHONPATH=str(Path(__file__).resolve().parents[2]))
    losses = []
    for trial in range(20):
        path = workspace.new_recording_path(f"killed {trial}")
        child = subprocess.Popen([sys.executable, "-c", CHILD, str(path), ",".join(UR)], stdout=subprocess.PIPE, env=env, text=True)
        started_at = int(child.stdout.readline())
        time.sleep(float(rng.uniform(0.2, 1.5)))
        live = {e.name for e in workspace.scan()}  # a scan while the writer lives leaves its bag alone
        assert f"killed {trial}" not in live and path.is_dir() and not (path / "metadata.yaml").exists()
        killed_at = time.time_ns()
        child.send_signal(signal.SIGKILL)
        child.wait(10)
        child.stdout.close()
        capsys.readouterr()
        assert cli.main(["info", str(path), "--json"]) == 0  # readable as it is, before any scan recovers it
        assert "was not closed" in capsys.readouterr().out

        entries = {e.name: e for e in workspace.scan()}  # recovers the killed bag
        assert entries[f"killed {trial}"].damaged is None, entries[f"killed {trial}"].damaged
        assert entries["already there"].damaged is None
        metadata = yaml.safe_load((path / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
        last_stamp = started_at
        if metadata["message_count"]:
            last_stamp = metadata["starting_time"]["nanoseconds_since_epoch"] + metadata["duration"]["nanoseconds"]
            assert len(load_demonstration(path).times) == metadata["message_count"] // 3
        losses.append((killed_at - last_stamp) / 1e9)
    print(f"SIGKILL trials: data lost [s] = {sorted(round(v, 3) for v in losses)}")
    assert max(losses) <= 0.3, losses
    assert min(losses) >= 0.0
    assert len(workspace.trash_items()) == 0  # originals of recovered bags are kept, but are not "deleted items"
    assert len([p for p in workspace.trash.iterdir() if "unclosed" in p.name]) == 20
    assert len(load_demonstration(keeper).times) == 2


def test_a_scan_leaves_a_recording_in_progress_alone(tmp_path: Path) -> None:
    workspace = Workspace(tmp_path / "ws")
    path = workspace.new_recording_path("live")
    writer = RecordingWriter(path, INFO)
    try:
        for i in range(300):  # 0.6 s at 500 Hz, committed along the way, the bag not closed yet
            writer.write_sample(i * 2_000_000, np.full(6, i * 1e-3))
        assert path.is_dir() and not (path / "metadata.yaml").exists()
        assert "live" not in {e.name for e in workspace.scan()}
        assert path.is_dir() and not any(workspace.trash.iterdir())  # not "recovered" into the trash
        with pytest.raises(InputError, match="already exists"):
            RecordingWriter(path.parent / "live", INFO)  # nor taken over by a second writer
        waiting = RecordingWriter(path.parent / "next", INFO)  # owned before its first sample creates the bag
        with pytest.raises(InputError, match=f"'next' is being written by process {os.getpid()}"):
            RecordingWriter(path.parent / "next", INFO)
        waiting.close()
    finally:
        writer.close()
    entries = {e.name: e for e in workspace.scan()}
    assert entries["live"].damaged is None and len(load_demonstration(path).times) == 300
    assert not any(p.name.startswith(".") for p in workspace.recordings.iterdir())  # the lock is gone


def test_a_recording_that_cannot_be_created_says_so_and_leaves_nothing(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="cannot create the recording /proc/kinteach-test"):
        RecordingWriter(Path("/proc/kinteach-test"), INFO)
