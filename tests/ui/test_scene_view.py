"""The cell view: 2D projections offscreen, OpenGL under X; the simulated hand follows keys and drags."""

from __future__ import annotations

import numpy as np
import pytest
from PySide6.QtCore import QPoint, Qt
from PySide6.QtGui import QImage

from kinteach_gui.robot.kinematics import tcp_poses
from kinteach_gui.robot.model import load_robot
from kinteach_gui.robot.scene import default_scene, scene_from_dict
from kinteach_gui.ui.scene_view import NUDGE_M, SceneView, opengl_available, shape_mesh


@pytest.fixture
def view(qtbot) -> SceneView:
    widget = SceneView(load_robot("ur5e"), default_scene(), hand=True)
    qtbot.addWidget(widget)
    widget.resize(800, 450)
    widget.show()
    return widget


def test_offscreen_falls_back_to_top_and_side_projections(view: SceneView) -> None:
    assert not opengl_available() and not view.is_3d
    assert [plot.getPlotItem().titleLabel.text for plot, *_ in view._impl.views] == ["Top view (X–Y)", "Side view (X–Z)"]
    model, scene = view.model, view.scene
    q = model.home + 0.2
    view.set_configuration(q)
    expected_tcp = tcp_poses(model, q[None], scene.flange_T_tcp, scene.world_T_base)[0, :3, 3]
    np.testing.assert_allclose(view.tcp, expected_tcp, atol=1e-12)
    _, axes, arm, *_ = view._impl.views[1]
    x, z = arm.getData()
    assert (x[-1], z[-1]) == pytest.approx((expected_tcp[0], expected_tcp[2]))  # the drawn chain ends at the TCP


def test_paths_and_markers_are_drawn_and_named_in_the_legend(view: SceneView) -> None:
    path = np.column_stack([np.linspace(0.3, 0.5, 20), np.zeros(20), np.full(20, 0.3)])
    view.set_path("plan", path)
    view.set_markers(np.array([[0.4, 0.0, 0.3]]))
    assert "plan" in view.legend.text() and "violation" in view.legend.text()
    _, _, _, lines, markers, _ = view._impl.views[0]
    np.testing.assert_allclose(lines["plan"].getData()[0], path[:, 0])
    assert len(markers.data) == 1
    view.set_path("plan", None)
    view.set_markers(None)
    assert "plan" not in view.legend.text() and len(markers.data) == 0


@pytest.mark.parametrize(("key", "step"), [(Qt.Key.Key_Right, (1, 0, 0)), (Qt.Key.Key_Down, (0, -1, 0)), (Qt.Key.Key_PageUp, (0, 0, 1))])
def test_keys_nudge_the_hand_from_the_tool(qtbot, view: SceneView, key, step) -> None:
    with qtbot.waitSignal(view.handMoved) as moved:
        qtbot.keyClick(view, key)
    np.testing.assert_allclose(moved.args[0], view.tcp + NUDGE_M * np.array(step))
    with qtbot.waitSignal(view.handMoved) as again:  # a second press moves on from the hand, not the tool
        qtbot.keyClick(view, key)
    np.testing.assert_allclose(again.args[0], view.tcp + 2 * NUDGE_M * np.array(step))


def test_ctrl_drag_in_the_top_view_pulls_the_hand_to_the_pointer(qtbot, view: SceneView) -> None:
    plot = view._impl.views[0][0]
    box = plot.getPlotItem().vb
    target = np.array([0.3, -0.2])
    point = plot.mapFromScene(box.mapViewToScene(pg_point(*target)))
    with qtbot.waitSignal(view.handMoved) as moved:
        qtbot.mousePress(plot.viewport(), Qt.MouseButton.LeftButton, Qt.KeyboardModifier.ControlModifier, point)
    np.testing.assert_allclose(moved.args[0][:2], target, atol=0.01)
    assert moved.args[0][2] == pytest.approx(view.tcp[2])  # the top view leaves the height alone
    with qtbot.waitSignal(view.handReleased):
        qtbot.mouseRelease(plot.viewport(), Qt.MouseButton.LeftButton, Qt.KeyboardModifier.ControlModifier, point)


def pg_point(x: float, y: float):
    from PySide6.QtCore import QPointF

    return QPointF(x, y)


def test_every_scene_shape_has_closed_outward_faces() -> None:
    scene = default_scene()
    for shape in (scene.table, *scene.tool_shapes, *scene.obstacles):
        points, faces = shape_mesh(shape)
        a, b, c = points[faces[:, 0]], points[faces[:, 1]], points[faces[:, 2]]
        outward = np.einsum("ij,ij->i", np.cross(b - a, c - a), a - points.mean(axis=0))
        assert np.all(outward >= -1e-12), shape.name
        edges = np.sort(np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]]), axis=1)
        _, counts = np.unique(edges, axis=0, return_counts=True)
        assert np.all(counts == 2), f"{shape.name}: an open mesh"  # every edge shared by exactly two faces


def _with_box(xyz=(0.4, 0.3, 0.15)):
    source = dict(default_scene().source)
    source["obstacles"] = [{"name": "bin", "type": "box", "size": [0.2, 0.2, 0.3], "xyz": list(xyz)}]
    return scene_from_dict(source)


def test_a_new_scene_is_drawn_and_the_paths_and_pose_stay(view: SceneView) -> None:
    path = np.column_stack([np.linspace(0.3, 0.5, 20), np.zeros(20), np.full(20, 0.3)])
    view.set_path("plan", path)
    view.set_markers(np.array([[0.4, 0.0, 0.3]]))
    q = view.model.home + 0.3
    view.set_configuration(q)
    old = view._impl
    view.set_scene(_with_box())
    assert view._impl is not old and view.scene.obstacles[0].name == "bin"
    top, axes, arm, lines, markers, _ = view._impl.views[0]
    outlines = [item for item in top.getPlotItem().listDataItems() if item not in (arm, *lines.values())]
    assert any(np.allclose(sorted(set(np.round(item.getData()[0], 6))), [0.3, 0.5]) for item in outlines)  # the bin
    np.testing.assert_allclose(lines["plan"].getData()[0], path[:, 0])
    assert len(markers.data) == 1 and np.array_equal(view.q, q)
    same = view._impl
    view.set_scene(view.scene)  # the same scene: nothing rebuilt
    assert view._impl is same


@pytest.mark.xvfb
def test_under_x_a_new_scene_is_drawn_with_the_camera_kept(qtbot) -> None:
    view = _shown(qtbot, hand=False)
    gl = view._impl
    gl.setCameraPosition(distance=3.0, elevation=40, azimuth=10)
    qtbot.wait(50)
    before = gl.grabFramebuffer()
    view.set_scene(_with_box((0.0, -0.35, 0.15)))
    qtbot.wait(100)
    assert view._impl is not gl and view._impl.opts["distance"] == 3.0 and view._impl.opts["azimuth"] == 10
    assert _difference(before, view._impl.grabFramebuffer()) > 0.005  # the bin is drawn


@pytest.mark.xvfb
def test_under_x_the_view_is_opengl_and_shows_the_robot(qtbot) -> None:
    view = SceneView(load_robot("ur5e"), default_scene())
    qtbot.addWidget(view)
    view.resize(640, 420)
    view.show()
    qtbot.waitExposed(view)
    assert opengl_available() and view.is_3d
    gl = view._impl
    empty = gl.grabFramebuffer()
    for item, _ in gl.bodies:
        item.setVisible(False)
    for item, _ in gl.tools:
        item.setVisible(False)
    qtbot.wait(50)
    without_robot = gl.grabFramebuffer()
    for item, _ in gl.bodies + gl.tools:
        item.setVisible(True)
    changed = _difference(empty, without_robot)
    assert changed > 0.02  # the robot covers a visible part of the view
    view.set_configuration(view.model.home + np.array([0.8, 0, 0, 0, 0, 0]))
    qtbot.wait(50)
    assert _difference(empty, gl.grabFramebuffer()) > 0.01  # and it is drawn where FK puts it


def _shown(qtbot, hand: bool) -> SceneView:
    """A 640×420 view of the UR5e, exposed (with a simulated hand or not)."""
    view = SceneView(load_robot("ur5e"), default_scene(), hand=hand)
    qtbot.addWidget(view)
    view.resize(640, 420)
    view.show()
    qtbot.waitExposed(view)
    return view


@pytest.mark.xvfb
def test_under_x_ctrl_drag_moves_the_hand_the_way_the_pointer_goes(qtbot) -> None:
    view = _shown(qtbot, hand=True)
    gl = view._impl
    gl.setCameraPosition(distance=2.0, elevation=0, azimuth=-90)  # looking along +y: screen right is +x
    start = QPoint(300, 200)
    moves = []
    view.handMoved.connect(lambda p: moves.append(p))
    qtbot.mousePress(gl, Qt.MouseButton.LeftButton, Qt.KeyboardModifier.ControlModifier, start)
    qtbot.mouseMove(gl, QPoint(360, 140))
    qtbot.mouseRelease(gl, Qt.MouseButton.LeftButton, Qt.KeyboardModifier.ControlModifier, QPoint(360, 140))
    assert len(moves) >= 2
    delta = moves[-1] - moves[0]
    assert delta[0] > 0.02 and delta[2] > 0.02 and abs(delta[1]) < 1e-6  # right and up, in the camera plane


@pytest.mark.xvfb
def test_under_x_arrow_keys_nudge_the_hand_without_turning_the_camera(qtbot) -> None:
    """They used to do both."""
    view = _shown(qtbot, hand=True)
    gl = view._impl
    gl.setFocus()
    camera = (gl.opts["azimuth"], gl.opts["elevation"])
    with qtbot.waitSignal(view.handMoved) as moved:
        qtbot.keyClick(gl, Qt.Key.Key_Left)
    qtbot.wait(100)  # pyqtgraph's key timer would have turned the camera by now
    np.testing.assert_allclose(moved.args[0], view.tcp + NUDGE_M * np.array([-1.0, 0.0, 0.0]))
    assert (gl.opts["azimuth"], gl.opts["elevation"]) == camera
    plain = _shown(qtbot, hand=False)  # no simulated hand: the keys turn the camera
    before = plain._impl.opts["azimuth"]
    qtbot.keyPress(plain._impl, Qt.Key.Key_Left)
    qtbot.wait(50)
    qtbot.keyRelease(plain._impl, Qt.Key.Key_Left)
    assert plain._impl.opts["azimuth"] != before


def _difference(a: QImage, b: QImage) -> float:
    """Fraction of pixels that differ between two same-sized images."""
    def pixels(image: QImage) -> np.ndarray:
        image = image.convertToFormat(QImage.Format.Format_RGB888)
        data = np.frombuffer(image.constBits(), dtype=np.uint8, count=image.sizeInBytes())
        return data.reshape(image.height(), image.bytesPerLine())[:, : image.width() * 3].copy()  # before the image goes

    return float(np.mean(np.any(pixels(a).reshape(a.height(), -1, 3) != pixels(b).reshape(b.height(), -1, 3), axis=2)))


def test_without_a_simulated_hand_keys_and_ctrl_drag_do_nothing(qtbot) -> None:
    view = SceneView(load_robot("ur5e"), default_scene())  # a real robot: a real hand guides it
    qtbot.addWidget(view)
    view.resize(800, 450)
    view.show()
    moves = []
    view.handMoved.connect(moves.append)
    qtbot.keyClick(view, Qt.Key.Key_Left)
    plot = view._impl.views[0][0]
    qtbot.mousePress(plot.viewport(), Qt.MouseButton.LeftButton, Qt.KeyboardModifier.ControlModifier, QPoint(200, 150))
    qtbot.mouseRelease(plot.viewport(), Qt.MouseButton.LeftButton, Qt.KeyboardModifier.ControlModifier, QPoint(220, 150))
    assert moves == [] and view.hand_target is None
    assert "Ctrl+drag" not in view.hint.text()
