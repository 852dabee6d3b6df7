"""The robot in its cell: robot hulls posed by FK, table, tool, obstacles, paths, violation markers.

Two views with one interface (`SceneView`): an OpenGL 3D view (mouse orbit and zoom; Ctrl+drag
pulls the simulated hand) when the platform has OpenGL, and top (XY) and side (XZ) projections
otherwise (the offscreen platform), so every screen works everywhere. Arrow keys and
Page Up/Down nudge the hand by `NUDGE_M` in world x, y and z.
"""

from __future__ import annotations

import math

import numpy as np
import pyqtgraph as pg
from PySide6.QtCore import Qt, Signal
from PySide6.QtGui import QGuiApplication, QKeyEvent, QMatrix4x4, QOpenGLContext
from PySide6.QtWidgets import QHBoxLayout, QLabel, QVBoxLayout, QWidget

from kinteach_gui.robot.kinematics import attach, joint_poses
from kinteach_gui.robot.model import RobotModel, hull_mesh, outward_faces
from kinteach_gui.robot.scene import Scene, Shape

NUDGE_M = 0.01
#: The keys that nudge the hand, and the direction each moves it (world x, y, z).
NUDGE_STEPS = {Qt.Key.Key_Left: (-1, 0, 0), Qt.Key.Key_Right: (1, 0, 0), Qt.Key.Key_Up: (0, 1, 0),
               Qt.Key.Key_Down: (0, -1, 0), Qt.Key.Key_PageUp: (0, 0, 1), Qt.Key.Key_PageDown: (0, 0, -1)}
PATH_LABELS = {"demo": "demonstration", "reproduction": "reproduction", "plan": "plan", "live": "TCP path",
               "unreachable": "out of reach", "original": "path held", "refined": "refined path",
               "mean": "mean of the demonstrations"}
PATH_COLORS = {
    "demo": (0.20, 0.45, 0.85, 1.0),
    "reproduction": (0.95, 0.55, 0.10, 1.0),
    "plan": (0.15, 0.65, 0.30, 1.0),
    "live": (0.85, 0.20, 0.60, 1.0),
    "unreachable": (0.90, 0.10, 0.10, 1.0),
    "original": (0.45, 0.50, 0.55, 1.0),
    "refined": (0.10, 0.60, 0.85, 1.0),
    "mean": (0.20, 0.45, 0.85, 1.0),
}
TUBE_COLOR = (0.20, 0.45, 0.85, 0.35)
#: The ±2σ tube is drawn as rings around the path: this many rings at most, of this many points.
TUBE_RINGS = 60
TUBE_RING_POINTS = 16


def tube_rings(points: np.ndarray, radius: np.ndarray) -> np.ndarray:
    """Rings of ``radius`` (N,) [m] across the path ``points`` (N, 3) [m], as segment pairs (2·R·P, 3) for line drawing."""
    index = np.unique(np.linspace(0, len(points) - 1, min(TUBE_RINGS, len(points))).astype(int))
    tangent = np.gradient(points, axis=0)[index]
    tangent /= np.maximum(np.linalg.norm(tangent, axis=1), 1e-12)[:, None]
    helper = np.where(np.abs(tangent[:, 2:3]) < 0.9, [[0.0, 0.0, 1.0]], [[1.0, 0.0, 0.0]])
    u = np.cross(tangent, helper)
    u /= np.maximum(np.linalg.norm(u, axis=1), 1e-12)[:, None]  # a path at rest has no tangent: a point, not NaN
    v = np.cross(tangent, u)
    angles = np.linspace(0, 2 * np.pi, TUBE_RING_POINTS + 1)
    ring = (points[index, None, :] + radius[index, None, None]
            * (np.cos(angles)[None, :, None] * u[:, None, :] + np.sin(angles)[None, :, None] * v[:, None, :]))
    return np.stack([ring[:, :-1], ring[:, 1:]], axis=2).reshape(-1, 3)
ROBOT_COLOR = (0.72, 0.76, 0.80, 1.0)
TOOL_COLOR = (0.35, 0.35, 0.40, 1.0)
TABLE_COLOR = (0.62, 0.50, 0.36, 1.0)
OBSTACLE_COLOR = (0.85, 0.35, 0.30, 0.9)
MARKER_COLOR = (0.9, 0.05, 0.05, 1.0)
HAND_COLOR = (1.0, 0.8, 0.1, 1.0)


def opengl_available() -> bool:
    """Whether this platform can show an OpenGL view (the offscreen platform cannot)."""
    if QGuiApplication.platformName() in ("offscreen", "minimal", "vnc"):
        return False
    context = QOpenGLContext()
    return bool(context.create())


def shape_mesh(shape: Shape) -> tuple[np.ndarray, np.ndarray]:
    """Points (k, 3) and triangle faces (f, 3) of a scene shape in its own frame [m]."""
    if shape.type == "box":
        half = np.asarray(shape.size) / 2
        corners = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], dtype=float) * half
        return corners, outward_faces(corners, np.array([[0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5], [0, 4, 5], [0, 5, 1],
                                                         [2, 3, 7], [2, 7, 6], [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3]],
                                                        dtype=np.int32))
    from pyqtgraph.opengl import MeshData  # PyOpenGL: imported only when a mesh is built

    if shape.type == "sphere":
        mesh = MeshData.sphere(rows=10, cols=16, radius=shape.radius)
        return mesh.vertexes(), mesh.faces()
    if shape.type == "cylinder":
        mesh = MeshData.cylinder(rows=1, cols=20, radius=[shape.radius, shape.radius], length=shape.length)
        points = mesh.vertexes() - np.array([0.0, 0.0, shape.length / 2])
        ring = len(points) // 2  # close the ends with fans around their centres
        caps = [points, [[0.0, 0.0, -shape.length / 2], [0.0, 0.0, shape.length / 2]]]
        faces = [mesh.faces()]
        for end, centre in ((0, 2 * ring), (ring, 2 * ring + 1)):
            faces.append([[centre, end + i, end + (i + 1) % ring] for i in range(ring)])
        points = np.vstack(caps)
        return points, outward_faces(points, np.vstack(faces).astype(np.int32))
    return hull_mesh(shape.vertices)


def _transform(points: np.ndarray, world_T_frame: np.ndarray) -> np.ndarray:
    return points @ world_T_frame[:3, :3].T + world_T_frame[:3, 3]


class SceneView(QWidget):
    """The cell seen from outside.

    Signals
    -------
    handMoved(object)
        (3,) array [m]: the user pulls the simulated hand to this world point.
    handReleased()
        The user let go.
    """

    handMoved = Signal(object)
    handReleased = Signal()

    def __init__(self, model: RobotModel, scene: Scene, parent: QWidget | None = None, use_opengl: bool | None = None,
                 hand: bool = False) -> None:
        super().__init__(parent)
        self.model = model
        self.scene = scene
        self.hand_enabled = hand  # the simulated hand; a real robot is guided by a real one
        self.is_3d = opengl_available() if use_opengl is None else use_opengl
        self.hand_target: np.ndarray | None = None
        self.tcp: np.ndarray = np.zeros(3)
        self.q: np.ndarray | None = None
        self.paths: dict[str, np.ndarray] = {}
        self.tube: np.ndarray | None = None  # segment pairs of the ±2σ rings
        self.markers = np.zeros((0, 3))
        self.setFocusPolicy(Qt.FocusPolicy.StrongFocus)
        layout = QVBoxLayout(self)
        layout.setContentsMargins(0, 0, 0, 0)
        self._impl = _gl_scene_class()(self) if self.is_3d else _ProjectionScene(self)
        layout.addWidget(self._impl, 1)
        hint = "Drag: orbit · wheel: zoom" if self.is_3d else "Top (XY) and side (XZ) views"
        if hand:
            hint += " · Ctrl+drag: pull the tool · arrows, PgUp/PgDn: nudge"
        self.hint = QLabel(hint)
        self.hint.setStyleSheet("color: #5a6a75; font-size: 9pt;")
        self.legend = QLabel("")
        self.legend.setObjectName("pathLegend")
        row = QHBoxLayout()
        row.addWidget(self.hint, 1)
        row.addWidget(self.legend)
        layout.addLayout(row)
        self.set_configuration(model.home)

    # ----------------------------------------------------------------- API
    def set_configuration(self, q: np.ndarray) -> None:
        """Pose the robot at joints q (n_joints,) [rad]."""
        q = np.asarray(q, dtype=float)
        if self.q is not None and np.array_equal(q, self.q):
            return
        self.q = q.copy()
        world_T_joint = joint_poses(self.model, q[None], self.scene.world_T_base)
        flange = attach(world_T_joint, self.model.flange_joint, self.model.joint_T_flange)[0]
        self.tcp = (flange @ self.scene.flange_T_tcp)[:3, 3]
        self._impl.pose(world_T_joint, flange)

    def set_scene(self, scene: Scene) -> None:
        """Show the cell ``scene`` (new safety settings, or an edit being previewed); paths, markers,
        the hand, the arm's pose and a 3D view's camera stay as they were."""
        if scene is self.scene:
            return
        self.scene = scene
        old = self._impl
        self._impl = _gl_scene_class()(self) if self.is_3d else _ProjectionScene(self)
        if self.is_3d:
            self._impl.opts.update({k: old.opts[k] for k in ("center", "distance", "elevation", "azimuth")})
        self.layout().replaceWidget(old, self._impl)
        old.hide()
        old.deleteLater()
        q, self.q = self.q, None
        self.set_configuration(q)
        for key, points in self.paths.items():
            self._impl.draw_path(key, points)
        self._impl.draw_tube(self.tube)
        self._impl.draw_markers(self.markers)
        self._impl.draw_hand(self.hand_target)

    def set_path(self, key: str, points: np.ndarray | None) -> None:
        """Show (or with None hide) the path ``key`` (one of `PATH_COLORS`): points (N, 3) [m]."""
        if points is None or len(points) == 0:
            self.paths.pop(key, None)
        else:
            self.paths[key] = np.asarray(points, dtype=float)[:, :3]
        self._impl.draw_path(key, self.paths.get(key))
        self._update_legend()

    def set_tube(self, points: np.ndarray | None, radius: np.ndarray | None) -> None:
        """Show a tube of ``radius`` (N,) [m] around ``points`` (N, 3) [m] (the ±2σ of several
        demonstrations), or with None hide it."""
        self.tube = None if points is None or radius is None or len(points) < 2 else tube_rings(
            np.asarray(points, dtype=float)[:, :3], np.asarray(radius, dtype=float))
        self._impl.draw_tube(self.tube)
        self._update_legend()

    def _update_legend(self) -> None:
        self.legend.setText("  ".join(
            f"<span style='color: rgb({int(255 * PATH_COLORS[k][0])}, {int(255 * PATH_COLORS[k][1])}, "
            f"{int(255 * PATH_COLORS[k][2])});'>■</span> {PATH_LABELS[k]}" for k in PATH_COLORS if k in self.paths)
            + ("  <span style='color: rgb(51, 115, 217);'>◯</span> ±2σ" if self.tube is not None else "")
            + ("  <span style='color: rgb(230, 20, 20);'>✖</span> violation" if len(self.markers) else ""))

    def set_markers(self, points: np.ndarray | None) -> None:
        """Violation markers at points (K, 3) [m]; None clears them."""
        self.markers = np.zeros((0, 3)) if points is None else np.asarray(points, dtype=float).reshape(-1, 3)
        self._impl.draw_markers(self.markers)
        self._update_legend()

    def set_hand(self, target: np.ndarray | None) -> None:
        """Where the simulated hand pulls (drawn as a yellow dot), or None."""
        self.hand_target = None if target is None else np.asarray(target, dtype=float).copy()
        self._impl.draw_hand(self.hand_target)

    # --------------------------------------------------------------- input
    def pull_hand(self, target: np.ndarray) -> None:
        """The user moved the hand to ``target`` (3,) [m] (ignored without a simulated hand)."""
        if not self.hand_enabled:
            return
        self.set_hand(target)
        self.handMoved.emit(self.hand_target.copy())

    def nudges(self, event: QKeyEvent) -> bool:
        """Whether ``event`` is a key that nudges the hand (the 3D view must not also orbit on it)."""
        return self.hand_enabled and Qt.Key(event.key()) in NUDGE_STEPS

    def keyPressEvent(self, event: QKeyEvent) -> None:  # noqa: N802 (Qt override)
        step = NUDGE_STEPS.get(Qt.Key(event.key())) if self.hand_enabled else None
        if step is None:
            super().keyPressEvent(event)
            return
        start = self.tcp if self.hand_target is None else self.hand_target
        self.pull_hand(start + NUDGE_M * np.array(step, dtype=float))


def _gl_scene_class():
    import pyqtgraph.opengl as gl

    def _mesh_item(points: np.ndarray, faces: np.ndarray, color) -> gl.GLMeshItem:
        # pyqtgraph's "shaded" program lights the faces wound clockwise seen from outside.
        return gl.GLMeshItem(vertexes=points, faces=faces[:, ::-1], color=color, shader="shaded", smooth=False)

    class GLScene(gl.GLViewWidget):
        def __init__(self, owner: SceneView) -> None:
            super().__init__()
            self.owner = owner
            self.setBackgroundColor((244, 246, 248))
            self.setCameraPosition(distance=2.2, elevation=22, azimuth=-60)
            self.opts["center"] = pg.Vector(0.0, 0.0, 0.3)
            self.setMinimumSize(320, 240)
            scene = owner.scene
            grid = gl.GLGridItem(color=(150, 160, 170, 120))
            grid.setSize(3, 3)
            grid.setSpacing(0.1, 0.1)
            table_bottom = _transform(shape_mesh(scene.table)[0], scene.table.parent_T_shape)[:, 2].min()
            grid.translate(0, 0, table_bottom - 0.001)  # the floor under the table, not through its top
            self.addItem(grid)
            self._static(scene.table, np.eye(4), TABLE_COLOR)
            for obstacle in scene.obstacles:
                self._static(obstacle, np.eye(4), OBSTACLE_COLOR)
            self.bodies = []
            for body in owner.model.bodies:
                points, faces = hull_mesh(body.vertices)
                item = _mesh_item(points, faces, ROBOT_COLOR)
                self.addItem(item)
                self.bodies.append((item, body))
            self.tools = []
            for shape in scene.tool_shapes:
                points, faces = shape_mesh(shape)
                item = _mesh_item(points, faces, TOOL_COLOR)
                self.addItem(item)
                self.tools.append((item, shape))
            self.lines = {}
            for key, color in PATH_COLORS.items():
                line = gl.GLLinePlotItem(pos=np.zeros((2, 3)), color=color, width=2.5, antialias=True)
                line.setVisible(False)
                self.addItem(line)
                self.lines[key] = line
            self.tube_item = gl.GLLinePlotItem(pos=np.zeros((2, 3)), color=TUBE_COLOR, width=1.0, mode="lines",
                                               antialias=True)
            self.tube_item.setVisible(False)
            self.addItem(self.tube_item)
            self.marker_item = gl.GLScatterPlotItem(pos=np.zeros((1, 3)), color=MARKER_COLOR, size=18, glOptions="opaque")
            self.marker_item.setVisible(False)
            self.addItem(self.marker_item)
            self.hand_item = gl.GLScatterPlotItem(pos=np.zeros((1, 3)), color=HAND_COLOR, size=16, glOptions="opaque")
            self.hand_item.setVisible(False)
            self.addItem(self.hand_item)
            self._drag_from = None

        def _static(self, shape: Shape, parent: np.ndarray, color) -> None:
            points, faces = shape_mesh(shape)
            points = _transform(points, parent @ shape.parent_T_shape)
            self.addItem(_mesh_item(points, faces, color))

        def pose(self, world_T_joint: np.ndarray, world_T_flange: np.ndarray) -> None:
            for item, body in self.bodies:
                frame = attach(world_T_joint, body.joint, body.joint_T_body, self.owner.scene.world_T_base)[0]
                item.setTransform(QMatrix4x4(*frame.ravel()))
            for item, shape in self.tools:
                item.setTransform(QMatrix4x4(*(world_T_flange @ shape.parent_T_shape).ravel()))

        def draw_path(self, key: str, points: np.ndarray | None) -> None:
            line = self.lines[key]
            line.setVisible(points is not None and len(points) > 1)
            if points is not None and len(points) > 1:
                line.setData(pos=points)

        def draw_tube(self, segments: np.ndarray | None) -> None:
            self.tube_item.setVisible(segments is not None)
            if segments is not None:
                self.tube_item.setData(pos=segments)

        def draw_markers(self, points: np.ndarray) -> None:
            self.marker_item.setVisible(len(points) > 0)
            if len(points):
                self.marker_item.setData(pos=points)

        def draw_hand(self, target: np.ndarray | None) -> None:
            self.hand_item.setVisible(target is not None)
            if target is not None:
                self.hand_item.setData(pos=target[None])

        # With a simulated hand the arrow and page keys nudge it; pyqtgraph would orbit on them too.
        def keyPressEvent(self, event) -> None:  # noqa: N802
            if self.owner.nudges(event):
                self.owner.keyPressEvent(event)
                event.accept()
                return
            super().keyPressEvent(event)

        def keyReleaseEvent(self, event) -> None:  # noqa: N802
            if self.owner.nudges(event):
                event.accept()
                return
            super().keyReleaseEvent(event)

        # Ctrl+drag pulls the hand in the plane facing the camera; everything else orbits/zooms.
        def mousePressEvent(self, event) -> None:  # noqa: N802
            if (self.owner.hand_enabled and event.modifiers() & Qt.KeyboardModifier.ControlModifier
                    and event.button() == Qt.MouseButton.LeftButton):
                owner = self.owner
                self._drag_from = (event.position(), owner.tcp.copy() if owner.hand_target is None else owner.hand_target.copy())
                owner.pull_hand(self._drag_from[1])
                return
            super().mousePressEvent(event)

        def mouseMoveEvent(self, event) -> None:  # noqa: N802
            if self._drag_from is None:
                super().mouseMoveEvent(event)
                return
            origin, start = self._drag_from
            delta = event.position() - origin
            view = np.array(self.viewMatrix().data()).reshape(4, 4)  # column-major: rows of the rotation
            right, up = view[:3, 0], view[:3, 1]
            scale = 2.0 * self.opts["distance"] * math.tan(math.radians(self.opts["fov"]) / 2) / max(self.width(), 1)
            self.owner.pull_hand(start + scale * (delta.x() * right - delta.y() * up))

        def mouseReleaseEvent(self, event) -> None:  # noqa: N802
            if self._drag_from is not None:
                self._drag_from = None
                self.owner.handReleased.emit()
                return
            super().mouseReleaseEvent(event)

    return GLScene


class _ProjectionScene(QWidget):
    """Top (XY) and side (XZ) projections: the robot as its chain of joint origins."""

    def __init__(self, owner: SceneView) -> None:
        super().__init__()
        self.owner = owner
        layout = QHBoxLayout(self)
        layout.setContentsMargins(0, 0, 0, 0)
        self.views = []
        self.tubes = []
        for title, axes in (("Top view (X–Y)", (0, 1)), ("Side view (X–Z)", (0, 2))):
            plot = _DragPlot(self, axes)
            plot.setBackground((244, 246, 248))
            plot.setTitle(title, color="#34434d", size="10pt")
            plot.setAspectLocked(True)
            plot.showGrid(x=True, y=True, alpha=0.25)
            plot.setLabel("bottom", "x", units="m")
            plot.setLabel("left", "y" if axes[1] == 1 else "z", units="m")
            self._outline(plot, owner.scene.table, axes, TABLE_COLOR)
            for obstacle in owner.scene.obstacles:
                self._outline(plot, obstacle, axes, OBSTACLE_COLOR)
            arm = plot.plot(pen=pg.mkPen((90, 100, 110), width=4), symbol="o", symbolSize=6, symbolBrush=(60, 70, 80))
            lines = {key: plot.plot(pen=pg.mkPen(tuple(int(255 * c) for c in color), width=2)) for key, color in PATH_COLORS.items()}
            tube = plot.plot(pen=pg.mkPen(tuple(int(255 * c) for c in TUBE_COLOR), width=1), connect="pairs")
            markers = pg.ScatterPlotItem(size=14, brush=pg.mkBrush(230, 20, 20), pen=pg.mkPen("w"), symbol="x")
            hand = pg.ScatterPlotItem(size=12, brush=pg.mkBrush(255, 200, 30), pen=pg.mkPen((120, 90, 0)))
            plot.addItem(markers)
            plot.addItem(hand)
            low, high = self._extent(owner, axes)
            # A fixed range: the axes are not re-rendered whenever the arm moves (the user can still zoom).
            plot.setRange(xRange=(low[0], high[0]), yRange=(low[1], high[1]), padding=0.02)
            plot.getPlotItem().disableAutoRange()
            layout.addWidget(plot)
            self.views.append((plot, axes, arm, lines, markers, hand))
            self.tubes.append(tube)

    @staticmethod
    def _extent(owner: SceneView, axes: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
        """The table and everything the arm can reach, in this projection [m]."""
        table = _transform(shape_mesh(owner.scene.table)[0], owner.scene.table.parent_T_shape)[:, axes]
        base = owner.scene.world_T_base[:3, 3][list(axes)]
        model = owner.model
        stretched = joint_poses(model, np.zeros(model.dof))  # q = 0 stretches UR arms and the Panda
        flange = attach(stretched, model.flange_joint, model.joint_T_flange)[0, :3, 3]
        stretched = stretched[0, :, :3, 3]
        tool = float(np.linalg.norm(owner.scene.flange_T_tcp[:3, 3]))
        reach = max(float(np.max(np.linalg.norm(stretched, axis=1))), float(np.linalg.norm(flange))) + tool + 0.05
        corners = np.vstack([table, base - reach, base + reach])
        low, high = corners.min(axis=0), corners.max(axis=0)
        if axes[1] == 2:
            low[1] = max(low[1], table[:, 1].min() - 0.05)
        return low, high

    @staticmethod
    def _outline(plot: pg.PlotWidget, shape: Shape, axes: tuple[int, int], color) -> None:
        points = _transform(shape_mesh(shape)[0], shape.parent_T_shape)[:, axes]
        low, high = points.min(axis=0), points.max(axis=0)
        rectangle = np.array([[low[0], low[1]], [high[0], low[1]], [high[0], high[1]], [low[0], high[1]], [low[0], low[1]]])
        rgb = tuple(int(255 * c) for c in color[:3])
        plot.plot(rectangle[:, 0], rectangle[:, 1], pen=pg.mkPen(rgb, width=2), fillLevel=None,
                  brush=pg.mkBrush(*rgb, 60))

    def pose(self, world_T_joint: np.ndarray, world_T_flange: np.ndarray) -> None:
        owner = self.owner
        chain = np.vstack([owner.scene.world_T_base[:3, 3], world_T_joint[0, :, :3, 3], world_T_flange[:3, 3], owner.tcp])
        for _, axes, arm, *_ in self.views:
            arm.setData(chain[:, axes[0]], chain[:, axes[1]])

    def draw_path(self, key: str, points: np.ndarray | None) -> None:
        for _, axes, _, lines, *_ in self.views:
            if points is None:
                lines[key].setData([], [])
            else:
                lines[key].setData(points[:, axes[0]], points[:, axes[1]])

    def draw_tube(self, segments: np.ndarray | None) -> None:
        for (_, axes, *_), tube in zip(self.views, self.tubes, strict=True):
            if segments is None:
                tube.setData([], [])
            else:
                tube.setData(segments[:, axes[0]], segments[:, axes[1]])

    def draw_markers(self, points: np.ndarray) -> None:
        for _, axes, _, _, markers, _ in self.views:
            markers.setData(points[:, axes[0]], points[:, axes[1]])

    def draw_hand(self, target: np.ndarray | None) -> None:
        for _, axes, _, _, _, hand in self.views:
            hand.setData([] if target is None else [target[axes[0]]], [] if target is None else [target[axes[1]]])


class _DragPlot(pg.PlotWidget):
    """A projection where Ctrl+drag moves the hand within the plotted plane."""

    def __init__(self, scene: _ProjectionScene, axes: tuple[int, int]) -> None:
        super().__init__()
        self._scene = scene
        self._axes = axes
        self._dragging = False

    def _pull(self, event) -> None:
        point = self.getPlotItem().vb.mapSceneToView(self.mapToScene(event.position().toPoint()))
        owner = self._scene.owner
        target = (owner.tcp if owner.hand_target is None else owner.hand_target).copy()
        target[self._axes[0]], target[self._axes[1]] = point.x(), point.y()
        owner.pull_hand(target)

    def mousePressEvent(self, event) -> None:  # noqa: N802
        if (self._scene.owner.hand_enabled and event.modifiers() & Qt.KeyboardModifier.ControlModifier
                and event.button() == Qt.MouseButton.LeftButton):
            self._dragging = True
            self._pull(event)
            return
        super().mousePressEvent(event)

    def mouseMoveEvent(self, event) -> None:  # noqa: N802
        if self._dragging:
            self._pull(event)
            return
        super().mouseMoveEvent(event)

    def mouseReleaseEvent(self, event) -> None:  # noqa: N802
        if self._dragging:
            self._dragging = False
            self._scene.owner.handReleased.emit()
            return
        super().mouseReleaseEvent(event)
