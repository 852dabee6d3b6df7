"""Movement primitives and learning (numpy only).

Every formulation has the same shape (dfki's movement_primitives style): construct with
hyperparameters, ``imitate(times, values)``, ``configure(start=, goal=, tau=)``,
``open_loop(dt)``, and for the engine ``reset()`` / ``step(dt, ...)``; learned attributes end
in ``_``; ``get_params()`` / ``from_params()`` convert to and from a motion file's fields.
"""

from kinteach_gui.core.errors import UnknownChoiceError
from kinteach_gui.motion.cartesian_dmp import CartesianDMP
from kinteach_gui.motion.joint_dmp import JointDMP
from kinteach_gui.motion.reversible_dmp import ReversibleDMP
from kinteach_gui.motion.rosdmp import RosDMP

FORMULATIONS = {"joint": JointDMP, "cartesian": CartesianDMP, "rosdmp": RosDMP, "reversible": ReversibleDMP}


def formulation_class(name: str):
    """The class of a formulation by its motion-file name; raises naming the valid ones."""
    try:
        return FORMULATIONS[name]
    except KeyError:
        raise UnknownChoiceError("formulation", name, FORMULATIONS) from None
