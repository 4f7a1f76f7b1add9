"""The watchdog: a run whose leader makes no progress ends, saying why.

A leader held up (by a follower parked in its way, say) would otherwise circle or wait until
``max_time`` and the run would end in a silent ``timeout``. The watchdog keeps the leader's
best progress along its path; when it has not grown by one body length for
``[simulation] stall_time`` seconds, the run ends with status ``"stalled"`` and a
:class:`Stall` report: where the leader is, and the fish nearest to the point it is making for
(the one in its way).
"""

from __future__ import annotations

import numpy as np

from .leader import LeaderStage
from .state import Setup, Stall, Step
from .trail import trail_point

__all__ = ["Stall", "WatchdogStage"]


class WatchdogStage:
    """Stage: end the run as ``"stalled"`` when the leader's progress stops (see the module)."""

    name = "watchdog"

    def __init__(self, setup: Setup, leader: LeaderStage) -> None:
        self.setup = setup
        self.leader = leader
        self.limit = setup.scenario.simulation.stall_time
        self.reset(setup)

    def reset(self, setup: Setup) -> None:
        self.best = 0.0
        self.since = 0.0
        self.report: Stall | None = None

    def __call__(self, step: Step) -> None:
        progress = step.leader_progress
        if progress >= self.best + self.setup.fish.length:
            self.best = progress
            self.since = step.time
            return
        if self.limit <= 0.0 or step.time - self.since < self.limit:
            return
        self.report = self._stall(step)
        step.ended = "stalled"

    def _stall(self, step: Step) -> Stall:
        pose = step.now.pose
        lookahead = self.leader.pursuit.lookahead
        aim = np.array(trail_point(self.setup.trail, step.leader_progress + lookahead))
        blocking = blocking_at = distance = None
        if pose.shape[0] > 1:
            gaps = np.hypot(*(pose[1:, :2] - aim).T)
            j = int(np.argmin(gaps))
            blocking, distance = j + 1, float(gaps[j])
            blocking_at = (float(pose[j + 1, 0]), float(pose[j + 1, 1]))
        return Stall(
            time=step.time,
            since=self.since,
            leader=(float(pose[0, 0]), float(pose[0, 1])),
            progress=float(step.leader_progress),
            length=float(self.setup.trail.length),
            blocking=blocking,
            blocking_at=blocking_at,
            blocking_distance=distance,
        )
