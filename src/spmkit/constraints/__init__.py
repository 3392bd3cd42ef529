"""Constraints on the robot's configurations, honoured by the planner and the tracker.

One protocol (:class:`Constraint`): margins at configurations (joint values and the
platform's rotation; ``>= 0`` holds) and a certified bound between two of them,
from how fast a margin can change (its Lipschitz constants, or a tighter bound a
constraint knows).  A constraint of your own subclasses it::

    import numpy as np
    from spmkit.constraints import Constraint

    class CameraCone(Constraint):
        name = "camera cone"          # labels in reports, plan.json and errors
        unit = "rad"
        rotation_lipschitz = 1.0      # |margin change| <= this x the platform's rotation angle
        joint_lipschitz = 0.0         #                  + this x the largest joint change (rad)

        def margins(self, joints, rotations):   # (N, 3) rad, (N, 3, 3) platform rotations
            axis = np.ones(3) / np.sqrt(3)      # -> (N,) or (N, k); >= 0 holds
            return np.radians(35) - np.arccos(np.clip(rotations[:, :, 0] @ axis, -1, 1))

and is passed to :func:`spmkit.plan` (``constraints=[...]``) and to the tracker
(:meth:`spmkit.online.Tracker.from_scenario`, ``constraints=[...]``).  The planner's
conflict search, its detours and its verification (every interval certified), the
tracker's certificate of every period and its stops, plan.json and the reports
all honour it.  Built-in keep-ins of the same kind: :class:`TiltTorsion` (the
scenario's ``[workspace] tilt``, ``torsion``) and :class:`DiskSeparation` (a coaxial
SPM's ``[robot] separation_min``, ``separation_max``).

The scenario's other constraints are constraints of the same class too, with the
planner's path protocol (:class:`PathConstraint`: margins along sampled paths, the
columns near a pose, a certified bound between samples from the motion):
:class:`BallConstraint` (obstacles and singular points), :class:`KCIConstraint`,
:class:`JointRangeConstraint`, :class:`InterferenceConstraint`; a constraint of yours
is measured on a plan's paths as a :class:`ConfigurationConstraint`.
"""

from .balls import BallConstraint
from .base import Constraint, check_constraint, margins_of
from .configuration import ConfigurationConstraint
from .interference import InterferenceConstraint
from .joints import JointRangeConstraint
from .kci import KCIConstraint
from .path import PathConstraint
from .separation import DiskSeparation
from .workspace import TiltTorsion

__all__ = ["BallConstraint", "ConfigurationConstraint", "Constraint", "DiskSeparation",
           "InterferenceConstraint", "JointRangeConstraint", "KCIConstraint", "PathConstraint",
           "TiltTorsion", "check_constraint", "margins_of"]
