"""The tables of the scenario format, one module each, in reading order.

A table read later may depend on earlier ones: ``[leader.profile]`` on the leader's speed
and the scenario file's directory, ``[followers]`` on ``[vehicle]``, ``[leader]`` and
``[spacing]``, ``[topology]`` on the number of followers and the duration, ``[solver]`` and
``[communication]`` on the duration, ``[nominal]`` on ``[vehicle]``, ``[sensors]`` on
``[communication]``, ``[traffic]`` on ``[followers]`` and the duration.
"""

from platoonlab.scenarios._tables import (
    actuator,
    communication,
    controller,
    delay,
    followers,
    history,
    leader,
    metrics,
    nominal,
    sensors,
    solver,
    spacing,
    topology,
    traffic,
    vehicle,
)
from platoonlab.scenarios._tables._base import ReadContext, Table

TABLES: tuple[Table, ...] = (
    Table("vehicle", vehicle.read, vehicle.write),
    Table("leader", leader.read, leader.write, prepare=leader.prepare),
    Table("spacing", spacing.read, spacing.write, prepare=spacing.prepare),
    Table("followers", followers.read, followers.write, required=True,
          prepare=followers.prepare),
    Table("topology", topology.read, topology.write, prepare=topology.prepare),
    Table("controller", controller.read, controller.write, prepare=controller.prepare,
          check=controller.check),
    Table("delay", delay.read, delay.write, prepare=delay.prepare),
    Table("history", history.read, history.write),
    Table("solver", solver.read, solver.write),
    Table("metrics", metrics.read, metrics.write),
    Table("nominal", nominal.read, nominal.write, optional=True),
    Table("actuator", actuator.read, actuator.write),
    Table("communication", communication.read, communication.write, optional=True,
          prepare=communication.prepare),
    Table("sensors", sensors.read, sensors.write),
    Table("traffic", traffic.read, traffic.write),
)
"""Every table, in the order :func:`~platoonlab.scenarios.from_mapping` reads them."""

__all__ = ["TABLES", "ReadContext", "Table"]
