"""The Motions tab: versions with their parents, rename, delete and undo, export and import, compare."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from kinteach_gui.storage.motion_file import load_motion
from tests.ui.workflow import App

pytestmark = pytest.mark.slow


@pytest.fixture
def two_versions(app: App) -> tuple[Path, Path]:
    recording = app.import_demo("pick")
    first = app.learn_motion(recording, "pick")
    app.learn.fields["n_bases"].setText("20")
    second = app.learn_motion(recording, "pick")
    app.window.tabs.setCurrentWidget(app.library)
    app.wait(lambda: any(i.text(0) == "v002" for i in app.library._items()))
    return first, second


def test_rename_delete_undo_export_import_and_the_other_tabs_follow(app: App, two_versions, tmp_path: Path) -> None:
    library = app.library
    library.select(two_versions[1])
    exported = library.export_selected(tmp_path / "out.yaml")
    assert exported is not None and exported.read_bytes() == two_versions[1].read_bytes()
    assert library.import_file(exported) is None and "same motion as pick v002" in library.message.text()
    stored = library.import_file(exported, "pick copy")
    assert stored is not None and stored.parent.name == "pick copy" and "imported from out.yaml" in load_motion(stored).notes
    hostile = tmp_path / "hostile.yaml"
    hostile.write_text("!!python/object/apply:os.system [echo]\n")
    assert library.import_file(hostile) is None
    assert "Not imported" in library.message.text() and "tag that is not allowed" in library.message.text()
    app.wait(lambda: any(i.text(0) == "pick copy" for i in library._items()))
    library.select(two_versions[0].parent)
    folder = library.rename_selected("pick from tray")
    assert folder is not None and load_motion(folder / "v002.yaml").name == "pick from tray"
    app.wait(lambda: app.execute.motion_combo.findData(str(folder / "v002.yaml")) >= 0)
    app.wait(lambda: any(i.data(0, 256) == str(folder / "v001.yaml") for i in library._items()))
    library.select(folder / "v001.yaml")
    library.delete_selected()
    assert "trash" in library.message.text() and not (folder / "v001.yaml").exists()
    app.wait(lambda: not any(i.data(0, 256) == str(folder / "v001.yaml") for i in library._items()))
    library.undo_delete()
    assert (folder / "v001.yaml").exists()
    app.wait(lambda: any(i.data(0, 256) == str(folder / "v001.yaml") for i in library._items()))
    library.select(folder)
    assert library.rename_selected("../x") is None and "Not renamed" in library.message.text()


def test_versions_are_listed_with_their_origin_and_two_are_compared(app: App, two_versions) -> None:
    library = app.library
    rows = {item.text(0): [item.text(c) for c in range(6)] for item in library._items()}
    assert rows["v001"][1] == "joint" and rows["v001"][5] == "pick" and float(rows["v001"][4]) > 1.0
    assert "pick" in rows and rows["v002"][1] == "joint"
    library.select(two_versions[0])
    assert "pick v001: joint, 6 joints" in library.details.text()
    library.compare_selected()
    assert "Select two versions" in library.message.text()
    library.select(two_versions[0])
    library.select(two_versions[1], add=True)
    assert library.compare_button.isEnabled()
    library.compare_selected()
    dof = app.engine.model.dof
    assert len(library.compare_plot.getPlotItem().listDataItems()) == 2 * dof
    differences = library.difference_plot.getPlotItem().listDataItems()
    assert len(differences) == dof
    largest = max(np.max(np.abs(curve.getOriginalDataset()[1])) for curve in differences)
    assert 0.01 < largest < 200  # 50 against 20 bases: the versions differ, by mrad, not by radians


def test_versions_of_different_durations_are_compared_at_equal_fractions(app: App) -> None:
    """The same motion taught at 2 s and at 4 s is the same path: by clock time it differed by 562 mrad."""
    from tests.storage.test_motion_files import motion

    workspace = app.controller.session.workspace
    names = app.engine.model.joint_names
    paths = [workspace.save_motion_version(motion(name="paced", robot="ur5e", joint_names=names, duration=d,
                                                  parameters={"K": 100.0, "D": 20.0, "n_bases": 50, "dt": 0.004}))
             for d in (2.0, 4.0)]
    app.controller.session.refresh_library()
    library = app.library
    app.wait(lambda: sum(i.data(0, 256) in map(str, paths) for i in library._items()) == 2)
    library.select(paths[0])
    library.select(paths[1], add=True)
    library.compare_selected()
    assert "equal fractions" in library.message.text()
    largest = max(np.max(np.abs(curve.getOriginalDataset()[1])) for curve in library.difference_plot.getPlotItem().listDataItems())
    assert largest < 5.0  # mrad: the same path, sampled at two rates
