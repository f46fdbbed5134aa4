"""``appell emulate --commands FILE.csv``: robots driven by a table of timed commands.

A CSV with the columns ``t,robot,v,w`` (s from the start, the robot's index, forward
speed in m/s, turn rate in rad/s; ``v_lat`` too for a holonomic base): from each row's
time on, that robot is told those speeds, as a client's VEL and RVEL would tell it
(the firmware's profiles and limits apply).  Rows are applied at the SIP on or after
their time, so a run of the table needs no client, and with ``--speedup max`` and a
``--seed`` two runs are the same run: their logs are byte for byte the same.
"""
from __future__ import annotations

import math
from bisect import bisect_right

from ..errors import AppellError
from ..tables import read_table

MAX_TIME = 1e7                  # s: about four months


def read_commands(path, robots: int, holonomic: bool):
    """(t, robot, v, w, v_lat) rows of the table, checked: times from 0 on and in order,
    robots among those emulated."""
    columns = ["t", "robot", "v", "w"]
    table = read_table(path, columns, "command table")
    lateral = "v_lat" in table.header
    if lateral and not holonomic:
        raise AppellError(f"{path}: column 'v_lat': this robot cannot move sideways")
    if lateral:                     # read again only for the optional column
        table = read_table(path, columns + ["v_lat"], "command table")
    rows = []
    last = 0.0
    for k, row in enumerate(table.data):
        line = table.lines[k]
        t, robot = float(row[0]), row[1]
        if not 0 <= t <= MAX_TIME:
            raise AppellError(f"{path}: line {line}, column 't': {t:g} s is outside "
                              f"0..{MAX_TIME:g}")
        if t < last:
            raise AppellError(f"{path}: line {line}, column 't': {t:g} s comes before the "
                              f"row above ({last:g} s); the rows must be in time order")
        if robot != math.floor(robot) or not 0 <= robot < robots:
            raise AppellError(f"{path}: line {line}, column 'robot': {robot:g} is not one "
                              f"of the robots 0..{robots - 1}")
        last = t
        rows.append((t, int(robot), float(row[2]), float(row[3]),
                     float(row[4]) if lateral else 0.0))
    return rows


class CommandScript:
    """One of the emulator's SIP listeners: the table's rows due by now, applied."""

    def __init__(self, emulator, rows):
        self.emulator, self.rows = emulator, rows
        self.robots = sorted({r[1] for r in rows})
        self.times = [r[0] for r in rows]
        self.next = 0

    def on_sip(self, now: float, states: dict) -> None:
        world = self.emulator.world
        due = bisect_right(self.times, world.time + 1e-9)
        for t, robot, v, w, v_lat in self.rows[self.next:due]:
            fw = world.robots[robot].firmware
            fw.touch(world.time)
            fw.set_velocity(v)
            fw.set_rot_velocity(w)
            if world.drive.holonomic:
                fw.set_lat_velocity(v_lat)
        self.next = max(self.next, due)
        for robot in self.robots:               # a driven robot is attended: no watchdog
            world.robots[robot].firmware.touch(world.time)
