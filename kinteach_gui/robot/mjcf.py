"""Write one robot in one scene as MuJoCo MJCF text, from the same objects the checker uses.

Body frames are the joint frames of `RobotModel`, geoms are the same convex hulls, tool
shapes and scene shapes; allowed-collision pairs become ``<exclude>`` entries, so MuJoCo and
the validator agree on what may touch. Six idle damper actuators at the TCP let a Cartesian
controller have its damping integrated implicitly. Nothing here imports MuJoCo: the simulation backend
compiles the text.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from collections import Counter

import numpy as np

from kinteach_gui.core.transforms import matrix_to_quaternion
from kinteach_gui.robot.collision import CollisionWorld
from kinteach_gui.robot.model import RobotModel
from kinteach_gui.robot.scene import Scene, Shape


def _fmt(values) -> str:
    return " ".join(f"{float(v):.9g}" for v in np.ravel(values))


def _place(element: ET.Element, pose: np.ndarray) -> None:
    element.set("pos", _fmt(pose[:3, 3]))
    element.set("quat", _fmt(matrix_to_quaternion(pose[:3, :3])))


#: Time constant of the tool's contacts [s] (critically damped).
TOOL_CONTACT_TIME_CONSTANT_S = 0.035


def collision_geom_names(model: RobotModel) -> list[str]:
    """The MuJoCo geom name of each of ``model.bodies``: its link, or ``link.i`` for a link covered
    by several convex pieces (the link name is what comes before the dot)."""
    counts = Counter(b.link for b in model.bodies)
    seen: Counter[str] = Counter()
    names = []
    for body in model.bodies:
        names.append(body.link if counts[body.link] == 1 else f"{body.link}.{seen[body.link]}")
        seen[body.link] += 1
    return names


def _shape_geom(parent: ET.Element, asset: ET.Element, shape: Shape, name: str, pose: np.ndarray, rgba: str) -> None:
    geom = ET.SubElement(parent, "geom", name=name, rgba=rgba)
    _place(geom, pose)
    if shape.type == "box":
        geom.set("type", "box")
        geom.set("size", _fmt(np.asarray(shape.size) / 2))
    elif shape.type == "cylinder":
        geom.set("type", "cylinder")
        geom.set("size", _fmt([shape.radius, shape.length / 2]))
    elif shape.type == "sphere":
        geom.set("type", "sphere")
        geom.set("size", _fmt([shape.radius]))
    else:
        ET.SubElement(asset, "mesh", name=f"mesh_{name}", vertex=_fmt(shape.vertices))
        geom.set("type", "mesh")
        geom.set("mesh", f"mesh_{name}")


#: [kg] what a sprung surface weighs (a plate: with a 2000 N/m spring, 10 Hz).
SPRUNG_MASS_KG = 0.5


def sprung_joint_name(shape: Shape) -> str:
    """The MuJoCo slide joint a sprung surface (``shape.spring``) moves on."""
    return f"spring:{shape.name}"


def _sprung_bodies(worldbody: ET.Element, asset: ET.Element, scene: Scene) -> list[str]:
    """Each sprung obstacle as a body on a slide joint along its own z axis (stops at ``-travel`` and where it stands),
    its weight carried (``gravcomp``) so it stands where the scene puts it; the bodies' names."""
    names = []
    for shape in scene.obstacles:
        if shape.spring is None:
            continue
        body = ET.SubElement(worldbody, "body", name=f"sprung:{shape.name}", gravcomp="1")
        _place(body, shape.parent_T_shape)
        spring = shape.spring
        # Its stops are stiff (a 4 ms time constant, twice the 2 ms step, critically damped): at MuJoCo's default a released plate rose up to 2 mm
        # above where it stands, into the space the check keeps free.
        ET.SubElement(body, "joint", name=sprung_joint_name(shape), type="slide", axis="0 0 1",
                      stiffness=f"{spring.stiffness:g}", damping=f"{spring.damping:g}", range=_fmt([-spring.travel, 0.0]),
                      solreflimit="0.004 1")
        _shape_geom(body, asset, shape, shape.name, np.eye(4), "0.55 0.7 0.55 1")
        body[-1].set("mass", f"{SPRUNG_MASS_KG:g}")
        names.append(body.get("name"))
    return names


def build_mjcf(model: RobotModel, scene: Scene, timestep: float = 0.002) -> str:
    """MJCF text (string) of ``model`` standing in ``scene``. Geom names equal collision-object names."""
    world = CollisionWorld(model, scene)
    root = ET.Element("mujoco", model=f"kinteach-{model.id}")
    ET.SubElement(root, "compiler", angle="radian", autolimits="true")
    ET.SubElement(root, "option", timestep=f"{timestep:g}", integrator="implicitfast")
    asset = ET.SubElement(root, "asset")
    worldbody = ET.SubElement(root, "worldbody")
    ET.SubElement(worldbody, "light", pos="0 0 3", dir="0 0 -1", directional="true")
    for shape in (scene.table, *scene.obstacles):
        if shape.spring is None:
            _shape_geom(worldbody, asset, shape, shape.name, shape.parent_T_shape, "0.75 0.7 0.6 1")

    bodies: dict[int, ET.Element] = {}
    base = ET.SubElement(worldbody, "body", name="robot_base")
    _place(base, scene.world_T_base)
    bodies[-1] = base
    for j in range(model.dof):
        parent = bodies[model.parents[j]]
        link = next((b.link for b in model.bodies if b.joint == j), model.joint_names[j])
        body = ET.SubElement(parent, "body", name=link)
        _place(body, model.joint_placements[j])
        inertia = model.pin_model.inertias[j + 1]
        if inertia.mass > 0:
            full = inertia.inertia
            ET.SubElement(body, "inertial", pos=_fmt(inertia.lever), mass=f"{inertia.mass:.9g}",
                          fullinertia=_fmt([full[0, 0], full[1, 1], full[2, 2], full[0, 1], full[0, 2], full[1, 2]]))
        else:
            ET.SubElement(body, "inertial", pos="0 0 0", mass="0.01", diaginertia="1e-5 1e-5 1e-5")
        joint = ET.SubElement(body, "joint", name=model.joint_names[j], type="hinge", axis=_fmt(model.axes[j]),
                              damping="0.5", armature="0.01")
        if np.isfinite(model.lower[j]) and np.isfinite(model.upper[j]):
            joint.set("range", _fmt([model.lower[j], model.upper[j]]))
        bodies[j] = body
    for obj, body, name in zip(world.links, model.bodies, collision_geom_names(model), strict=True):
        ET.SubElement(asset, "mesh", name=f"mesh_{name}", vertex=_fmt(body.vertices))
        geom = ET.SubElement(bodies[obj.joint], "geom", name=name, type="mesh", mesh=f"mesh_{name}", rgba="0.6 0.75 0.85 1")
        _place(geom, obj.frame_T_object)
    flange_body = bodies[model.flange_joint]
    site = ET.SubElement(flange_body, "site", name="flange", size="0.005")
    _place(site, model.joint_T_flange)
    tcp = ET.SubElement(flange_body, "site", name="tcp", size="0.005")
    _place(tcp, model.joint_T_flange @ scene.flange_T_tcp)
    for shape, obj in zip(scene.tool_shapes, world.tool, strict=True):
        _shape_geom(flange_body, asset, shape, obj.name, obj.frame_T_object, "0.3 0.3 0.3 1")
        # The tool's contacts are frictionless (a pen's tip, a wiper; the priority makes its condim the contact's): with
        # MuJoCo's friction (0.1–1) a tip sliding under an arm in freedrive made and lost its contact every 4–8 steps,
        # the measured force swinging by 2–11 N (std).
        flange_body[-1].set("condim", "1")
        flange_body[-1].set("priority", "1")
        # A softer contact than MuJoCo's default (0.02 s): a pen's felt tip gives a little (at the default a touch-down at
        # 1 cm/s struck 13–16 N where the hand pressed with 4).
        flange_body[-1].set("solref", f"{TOOL_CONTACT_TIME_CONSTANT_S:g} 1")

    sprung = _sprung_bodies(worldbody, asset, scene)  # after the arm: its joints come first in qpos and qvel

    # Six dampers acting at the TCP in world directions (their directions and gains set each cycle by a Cartesian
    # controller, zero otherwise): MuJoCo's implicit integrator then integrates Cartesian damping implicitly.
    ET.SubElement(worldbody, "site", name="world_frame", pos="0 0 0", size="0.001")
    actuators = ET.SubElement(root, "actuator")
    for k in range(6):
        ET.SubElement(actuators, "general", name=f"tcp_damper_{k}", site="tcp", refsite="world_frame",
                      gear=_fmt(np.eye(6)[k]), gaintype="fixed", gainprm="0", biastype="affine", biasprm="0 0 0")

    contact = ET.SubElement(root, "contact")
    names = {j: next((b.link for b in model.bodies if b.joint == j), model.joint_names[j]) for j in range(model.dof)}
    names[-1] = "robot_base"
    for pair in sorted(world.allowed, key=sorted):
        a, b = sorted(pair)
        body_a = next((names[o.joint] for o in world.links if o.name == a), None)
        body_b = next((names[o.joint] for o in world.links if o.name == b), None)
        if body_a and body_b and body_a != body_b:
            ET.SubElement(contact, "exclude", body1=body_a, body2=body_b)
    for body in sprung:  # a sprung surface stands on the table (or beside the others) and slides without touching them
        ET.SubElement(contact, "exclude", body1="world", body2=body)
    ET.indent(root)
    return ET.tostring(root, encoding="unicode")
