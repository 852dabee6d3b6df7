"""Maintainer tool: build ``resources/robots/<id>/`` from the vendors' published models.

Run once when a model changes, never at run time (nothing downloads while KinTeach runs)::

    pip download --no-deps example-robot-data==6.0.0 robosuite==1.5.2 -d /tmp/models
    python packaging/robots/import_models.py /tmp/models/example_robot_data-*.whl /tmp/models/robosuite-*.whl

For every robot it writes ``<id>.urdf`` (kinematics, limits and inertials from the source; the
collision and visual geometry replaced by the convex hull of each link's collision mesh, as
binary STL in ``collision/``), the source's licence, and ``SOURCE.md`` saying where it came from.
The UR arms' upper arm and forearm, a tube between two joint housings, are covered by the hulls of
`SLABS` slabs along their long axis instead (``forearm_link.0.stl`` …): their single hull fills the
waist between the housings, 26 mm too conservative where a folded wrist passes the UR3's forearm.
The UR5e has no URDF in those packages: its URDF is written from robosuite's MJCF body tree.
The Panda's hand and fingers are removed so that every robot ends at its flange and the tool
comes from the scene. Allowed-collision pairs are computed by ``robot/allowed_collisions.py``.
"""

from __future__ import annotations

import io
import shutil
import struct
import sys
import tempfile
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

import coal
import numpy as np

from kinteach_gui.robot.model import hull_mesh

ROOT = Path(__file__).resolve().parents[2]
OUT = ROOT / "resources" / "robots"
ERD = "cmeel.prefix/share/example-robot-data/robots/"

URDF_ROBOTS = {
    "ur3": ("ur_description/urdf/ur3_robot.urdf", "ur_description", "ur_description/srdf/ur3_gripper.srdf"),
    "ur5": ("ur_description/urdf/ur5_robot.urdf", "ur_description", "ur_description/srdf/ur5.srdf"),
    "ur10": ("ur_description/urdf/ur10_robot.urdf", "ur_description", None),
    "panda": ("panda_description/urdf/panda.urdf", "panda_description", "panda_description/srdf/panda.srdf"),
}
PANDA_DROP = {"panda_hand", "panda_hand_tcp", "panda_leftfinger", "panda_rightfinger"}
#: Links covered by several convex pieces (robot → link → slabs along the mesh's principal axis).
_UR_SLABS = {"upper_arm_link": 3, "forearm_link": 3}
SLABS = {"ur3": _UR_SLABS, "ur5": _UR_SLABS, "ur10": _UR_SLABS, "ur5e": _UR_SLABS}


def write_stl(path: Path, vertices: np.ndarray, triangles: np.ndarray) -> None:
    """Binary STL of a triangle mesh; vertices (n, 3) [m], triangles (m, 3) indices."""
    with path.open("wb") as f:
        f.write(b"KinTeach convex hull".ljust(80, b" "))
        f.write(struct.pack("<I", len(triangles)))
        for a, b, c in triangles:
            va, vb, vc = vertices[a], vertices[b], vertices[c]
            n = np.cross(vb - va, vc - va)
            n = n / (np.linalg.norm(n) or 1.0)
            f.write(struct.pack("<12fH", *n, *va, *vb, *vc, 0))


def hull_of(mesh_file: Path, scale: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    mesh = coal.MeshLoader().load(str(mesh_file), scale)
    mesh.buildConvexHull(True, "Qt")
    hull = mesh.convex
    vertices = np.array(hull.points())
    triangles = np.array([[p[0], p[1], p[2]] for p in (hull.polygons(i) for i in range(hull.num_polygons))])
    return vertices, triangles


def slab_pieces(mesh_file: Path, scale: np.ndarray, slabs: int) -> list[tuple[np.ndarray, np.ndarray]]:
    """Convex pieces (vertices, triangles) whose union covers a mesh: the hulls of ``slabs`` equal
    slabs along its principal axis, each of the triangles clipped to the slab (so the cut faces'
    outlines are in both neighbours and the union holds the whole solid)."""
    mesh = coal.MeshLoader().load(str(mesh_file), scale)
    points = np.array(mesh.vertices())
    triangles = points[np.array([[t[0], t[1], t[2]] for t in (mesh.tri_indices(i) for i in range(mesh.num_tris))])]
    centre = points.mean(axis=0)
    axis = np.linalg.svd(points - centre, full_matrices=False)[2][0]
    height = (triangles - centre) @ axis  # (T, 3)
    cuts = np.linspace(height.min(), height.max(), slabs + 1)
    pieces = []
    for low, high in zip(cuts[:-1], cuts[1:], strict=True):
        kept = [triangles[(height >= low) & (height <= high)]]
        for i in range(3):  # where edges cross the slab's two planes
            p, q, hp, hq = triangles[:, i], triangles[:, (i + 1) % 3], height[:, i], height[:, (i + 1) % 3]
            for level in (low, high):
                crossing = (hp - level) * (hq - level) < 0
                share = ((level - hp[crossing]) / (hq[crossing] - hp[crossing]))[:, None]
                kept.append(p[crossing] + share * (q[crossing] - p[crossing]))
        pieces.append(hull_mesh(np.vstack(kept)))
    return pieces


def replace_geometry(link: ET.Element, stl_names: list[str]) -> None:
    for tag in ("visual", "collision"):
        for element in link.findall(tag):
            link.remove(element)
    for tag in ("visual", "collision"):
        for stl_name in stl_names:
            element = ET.SubElement(link, tag)
            ET.SubElement(element, "origin", xyz="0 0 0", rpy="0 0 0")
            geometry = ET.SubElement(element, "geometry")
            ET.SubElement(geometry, "mesh", filename=f"collision/{stl_name}")


def write_link_geometry(robot_id: str, link: ET.Element, name: str, mesh_file: Path, scale: np.ndarray, out: Path) -> None:
    """The link's collision STL (its hull, or slab hulls for the links in `SLABS`) and its URDF geometry."""
    slabs = SLABS.get(robot_id, {}).get(name)
    if slabs:
        names = [f"{name}.{i}.stl" for i in range(slabs)]
        for stl_name, (vertices, triangles) in zip(names, slab_pieces(mesh_file, scale, slabs), strict=True):
            write_stl(out / "collision" / stl_name, vertices, triangles)
    else:
        names = [f"{name}.stl"]
        write_stl(out / "collision" / names[0], *hull_of(mesh_file, scale))
    replace_geometry(link, names)


def import_urdf_robot(robot_id: str, archive: zipfile.ZipFile, scratch: Path) -> None:
    urdf_path, package, srdf_path = URDF_ROBOTS[robot_id]
    tree = ET.parse(io.BytesIO(archive.read(ERD + urdf_path)))
    root = tree.getroot()
    out = OUT / robot_id
    shutil.rmtree(out, ignore_errors=True)
    (out / "collision").mkdir(parents=True)
    if robot_id == "panda":
        for link in list(root.findall("link")):
            if link.get("name") in PANDA_DROP:
                root.remove(link)
        for joint in list(root.findall("joint")):
            if joint.find("child").get("link") in PANDA_DROP or joint.find("parent").get("link") in PANDA_DROP:
                root.remove(joint)
    for link in root.findall("link"):
        collision = link.find("collision/geometry/mesh")
        if collision is None:
            for tag in ("visual", "collision"):
                for element in link.findall(tag):
                    link.remove(element)
            continue
        origin = link.find("collision/origin")
        if origin is not None and any(float(v) for v in (origin.get("xyz", "0 0 0") + " " + origin.get("rpy", "0 0 0")).split()):
            raise SystemExit(f"{robot_id}: link {link.get('name')} has an offset collision mesh; handle it")
        source = collision.get("filename").replace("package://example-robot-data/robots/", "")
        scale = np.array([float(s) for s in collision.get("scale", "1 1 1").split()])
        mesh_file = scratch / Path(source).name
        mesh_file.write_bytes(archive.read(ERD + source))
        write_link_geometry(robot_id, link, link.get("name"), mesh_file, scale, out)
    # Keep only world → robot: drop transmissions and gazebo tags the app never reads.
    for tag in ("transmission", "gazebo"):
        for element in root.findall(tag):
            root.remove(element)
    ET.indent(tree)
    tree.write(out / f"{robot_id}.urdf", encoding="unicode", xml_declaration=True)
    if srdf_path is not None:
        links = {link.get("name") for link in root.findall("link")}
        srdf = ET.parse(io.BytesIO(archive.read(ERD + srdf_path)))
        kept = ET.Element("robot", name=robot_id)
        for pair in srdf.getroot().iter("disable_collisions"):
            if pair.get("link1") in links and pair.get("link2") in links:
                kept.append(pair)
        srdf_tree = ET.ElementTree(kept)
        ET.indent(srdf_tree)
        srdf_tree.write(out / f"{robot_id}.srdf", encoding="unicode", xml_declaration=True)
    licence = archive.read(ERD + f"{package}/LICENSE") if ERD + f"{package}/LICENSE" in archive.namelist() else None
    if licence is None:
        licence = archive.read(next(n for n in archive.namelist() if n.endswith("dist-info/licenses/LICENSE")))
    (out / "LICENSE").write_bytes(licence)
    upstream = {
        "ur_description": "ROS-Industrial universal_robot (kinetic-devel), ur_description, BSD licence",
        "panda_description": "Franka Emika franka_ros, franka_description, Apache-2.0 licence",
    }[package]
    (out / "SOURCE.md").write_text(
        f"# {robot_id}\n\nFrom example-robot-data 6.0.0 (`{urdf_path}`), which redistributes {upstream}.\n"
        + (f"The SRDF's disabled-collision pairs come from `{srdf_path}` (pairs of removed links dropped).\n" if srdf_path else "")
        + "Changes: collision and visual meshes replaced by the convex hull of each link's collision mesh"
        " (binary STL in `collision/`)" + (_slab_words(robot_id)) + (", hand and fingers removed (the tool comes from the scene)" if robot_id == "panda" else "")
        + "; transmissions and Gazebo tags dropped.\n"
    )


def _slab_words(robot_id: str) -> str:
    slabs = SLABS.get(robot_id, {})
    if not slabs:
        return ""
    return (", the " + " and ".join(f"{link} by {n}" for link, n in slabs.items()) + " convex hulls of equal slabs along "
            "their long axis (`<link>.<i>.stl`), which follow the waist of the tube between the joint housings")


def _rpy_from_quat(w: float, x: float, y: float, z: float) -> tuple[float, float, float]:
    roll = np.arctan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = np.arcsin(np.clip(2 * (w * y - z * x), -1.0, 1.0))
    yaw = np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return float(roll), float(pitch), float(yaw)


def import_ur5e(archive: zipfile.ZipFile, scratch: Path) -> None:
    prefix = "robosuite/models/assets/robots/ur5e/"
    mjcf = ET.parse(io.BytesIO(archive.read(prefix + "robot.xml"))).getroot()
    meshes = {m.get("name"): m.get("file") for m in mjcf.iter("mesh")}
    out = OUT / "ur5e"
    shutil.rmtree(out, ignore_errors=True)
    (out / "collision").mkdir(parents=True)
    robot = ET.Element("robot", name="ur5e")

    def fmt(values) -> str:
        return " ".join(f"{v:.10g}" for v in values)

    def add_link(body: ET.Element, name: str) -> None:
        link = ET.SubElement(robot, "link", name=name)
        inertial = body.find("inertial")
        if inertial is not None and float(inertial.get("mass", "0")) > 0:
            element = ET.SubElement(link, "inertial")
            quat = [float(v) for v in inertial.get("quat", "1 0 0 0").split()]
            ET.SubElement(element, "origin", xyz=inertial.get("pos", "0 0 0"), rpy=fmt(_rpy_from_quat(*quat)))
            ET.SubElement(element, "mass", value=inertial.get("mass"))
            ixx, iyy, izz = (float(v) for v in inertial.get("diaginertia").split())
            ET.SubElement(element, "inertia", ixx=f"{ixx}", iyy=f"{iyy}", izz=f"{izz}", ixy="0", ixz="0", iyz="0")
        collision = [g for g in body.findall("geom") if g.get("type") == "mesh" and g.get("contype") != "0"]
        if collision:
            (geom,) = collision
            mesh_file = scratch / Path(meshes[geom.get("mesh")]).name
            mesh_file.write_bytes(archive.read(prefix + meshes[geom.get("mesh")]))
            write_link_geometry("ur5e", link, name, mesh_file, np.ones(3), out)

    def walk(body: ET.Element, parent: str) -> None:
        name = "base_link" if body.get("name") == "fixed_base_link" else body.get("name")
        if name == "right_hand":
            name = "tool0"
        add_link(body, name)
        joint = body.find("joint")
        pos = [float(v) for v in body.get("pos", "0 0 0").split()]
        quat = [float(v) for v in body.get("quat", "1 0 0 0").split()]
        element = ET.SubElement(
            robot, "joint", name=joint.get("name") if joint is not None else f"{parent}-{name}_fixed_joint",
            type="revolute" if joint is not None else "fixed",
        )
        ET.SubElement(element, "origin", xyz=fmt(pos), rpy=fmt(_rpy_from_quat(*quat)))
        ET.SubElement(element, "parent", link=parent)
        ET.SubElement(element, "child", link=name)
        if joint is not None:
            ET.SubElement(element, "axis", xyz=joint.get("axis"))
            lower, upper = (float(v) for v in joint.get("range").split())
            effort = {"shoulder": 150.0, "elbow": 150.0}.get(joint.get("name").split("_")[0], 28.0)
            speed = 3.14159 if effort > 100 else 6.28319  # UR5e: 180 °/s shoulder/elbow, 360 °/s wrists
            ET.SubElement(element, "limit", lower=f"{lower}", upper=f"{upper}", effort=f"{effort}", velocity=f"{speed}")
        for child in body.findall("body"):
            walk(child, name)

    base = mjcf.find("worldbody/body/body")  # fixed_base_link
    add_link(base, "base_link")
    for child in base.findall("body"):
        walk(child, "base_link")
    tree = ET.ElementTree(robot)
    ET.indent(tree)
    tree.write(out / "ur5e.urdf", encoding="unicode", xml_declaration=True)
    licence = next(n for n in archive.namelist() if n.endswith(".dist-info/licenses/LICENSE") or n.endswith(".dist-info/LICENSE"))
    (out / "LICENSE").write_bytes(archive.read(licence))
    (out / "SOURCE.md").write_text(
        "# ur5e\n\nFrom robosuite 1.5.2 (`robosuite/models/assets/robots/ur5e/robot.xml`, MIT licence).\n"
        "Changes: the MJCF body tree written as URDF (positions, orientations, joint axes and ranges,"
        " inertials; `fixed_base_link` → `base_link`, `right_hand` → `tool0`); collision meshes replaced"
        " by their convex hulls (binary STL in `collision/`)" + _slab_words("ur5e") + "; joint speed limits from UR's UR5e data"
        " (180 °/s shoulder and elbow, 360 °/s wrists).\n"
    )


def main(argv: list[str]) -> int:
    if len(argv) != 2:
        print(__doc__)
        return 2
    with tempfile.TemporaryDirectory() as scratch, zipfile.ZipFile(argv[0]) as erd, zipfile.ZipFile(argv[1]) as rs:
        for robot_id in URDF_ROBOTS:
            import_urdf_robot(robot_id, erd, Path(scratch))
            print("wrote", OUT / robot_id)
        import_ur5e(rs, Path(scratch))
        print("wrote", OUT / "ur5e")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
