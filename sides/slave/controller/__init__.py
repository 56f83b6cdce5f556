"""The robot's controller without the bus: hands, balance, walking and the stack.

- :mod:`.controller`: :class:`RobotController`, one 5 ms period from the sensors to the servos;
- :mod:`.stack`: the Stack of Tasks, its features and tasks in their order, and the solve;
- :mod:`.inertia`: the joint-space inertia A and each hand's apparent inertia Λ (eq. (7));
- :mod:`.hands`: the master's wrenches and the hands' admittances (eq. (4));
- :mod:`.balance`: the stabilizer's CoM target and the CoM from the robot's sensors;
- :mod:`.walking`: the step decision (Sec. III-D) and the pattern generator's period.

The robot site (:mod:`sides.slave.site`) composes the controller with the physics, the link,
the cameras and the telemetry; tests and benchmarks build and step it without them.
"""

from sides.slave.controller.controller import RobotController
from sides.slave.controller.hands import AdmittanceDamping
from sides.slave.controller.walking import StepRule, Wish

__all__ = ["AdmittanceDamping", "RobotController", "StepRule", "Wish"]
