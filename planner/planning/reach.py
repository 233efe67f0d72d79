"""The reach map: where the bar can be put from the current configuration.

A grid of cells (5 cm) over the area the arms can reach holding the bar: the bar's
centre c is the midpoint of two palms, each within its arm's length of its
shoulder, so |c − s̄| ≤ R with s̄ the shoulders' midpoint and R the shorter arm's
length; and c_y ≥ wall_y + the palm's radius, or the bar's for spatial arms (both
grasp points in front of the wall).

Cells are solved outward from the bar's own cell, a breadth-first wave: each from the
solved neighbour it was reached from, by one terminal solve (the settle phase's NLP,
with no bound on the distance to the cell and a step of two cells), checked with
Pinocchio. Neighbouring cells are so joined by one safe step, and the cells form a
tree of safe steps rooted at the current configuration. A second sweep retries every
cell short of its centre from each better neighbour.

    REACHED  the bar gets within the goal tolerance of the cell's centre;
    SHORT    within r_o of it: a safe plan there ends short;
    NONE     no nearer than r_o, or the cell is outside the arms' area: no safe plan.

A map is also a way to its cells: `ReachMap.route(goal)` is the chain of verified steps to
the cell nearest the goal, which `Planner.plan_goal` follows when the straight path
ends short, so that a plan to a cell does what the cell's colour says.

`ReachMapBuilder` is built one solve at a time (`step`), so the planner service can put it
aside the moment a goal arrives and take it up again after. The map is a function of its
start alone: its solver is its own (`ContactNLP.instance`), so the goals planned between its
steps change nothing in it, and its budget is a number of solves, not of seconds, so a
slower machine or a busier hour builds the same map.
"""

from __future__ import annotations

import enum
import time
from collections import deque
from dataclasses import dataclass, field

import numpy as np

from planner.nlp import Solution, Terminal, modes
from planner.physics import link_of, violations
from planner.planning.problems import Problems
from planner.planning.settle import SETTLE_W_MOTION, SETTLE_W_OBJECT

#: m between cell centres
SPACING = 0.05
#: rad: a map built from a configuration is the map of any within this of it in every joint
#: (the planner service builds it again when the robot moves farther)
SAME_START_RAD = 5e-3
#: terminal solves a map may take: a whole map from the start takes 363 on the paper scene, 194 on
#: Valkyrie (ReachMapBuilder(...).build().solves); a bound in solves, never in seconds, keeps it one map
MAX_SOLVES = 600


class CellVerdict(enum.IntEnum):
    REACHED = 0
    SHORT = 1
    NONE = 2


@dataclass
class Cell:
    """One cell: its centre, and the best safe configuration found for it."""

    centre: np.ndarray  # (2,) m
    inside: bool  # within the arms' area
    error: float = np.inf  # m, from the bar's centre to the cell's, at `solution`
    solution: Solution | None = None
    bar: np.ndarray | None = None  # (2,) m, the bar's centre at `solution`
    parent: tuple[int, int] | None = None
    #: the verified steps (centre, solution) from the start to `solution`, each solved from the one before:
    #: fixed when the cell is solved, so a parent solved again later leaves it whole
    route: tuple = ()


@dataclass(frozen=True)
class ReachMap:
    """A finished reach map.

    Attributes:
        xs, ys: (nx,), (ny,) m, the cell centres' coordinates.
        verdict: (nx, ny) CellVerdict per cell.
        error: (nx, ny) m, the bar's closest approach to each centre (inf where no safe plan was found).
        start: (n,) rad, the configuration it was built from.
        seconds: its build time, s of solving.
        solves: terminal solves it took.
        cells: the solved cells by (i, j), each with its route of verified steps from the
            start (the tree of safe steps that `route` follows); not on the wire.
    """

    xs: np.ndarray
    ys: np.ndarray
    verdict: np.ndarray
    error: np.ndarray
    start: np.ndarray
    seconds: float
    solves: int
    cells: dict = field(default_factory=dict, repr=False, compare=False)

    def covers(self, q: np.ndarray) -> bool:
        """Whether this is the map of configuration q."""
        return same_start(self.start, q)

    def route(self, goal: np.ndarray) -> list[tuple[np.ndarray, Solution]]:
        """The steps (cell centre, its solution) from the start to the cell whose bar ends nearest `goal`.

        Only cells with a safe plan (verdict REACHED or SHORT) are ends; the start's own
        cell is not a step, so an empty route means no cell does better than the start.
        """
        ends = [c for ij, c in self.cells.items() if self.verdict[ij] != CellVerdict.NONE]
        if not ends:
            return []
        return list(min(ends, key=lambda c: float(np.linalg.norm(c.bar - goal))).route)

    def counts(self) -> dict[str, int]:
        return {v.name.lower(): int(np.sum(self.verdict == v)) for v in CellVerdict}


def same_start(start: np.ndarray, q: np.ndarray) -> bool:
    """Every joint of q within SAME_START_RAD of start's."""
    return bool(np.max(np.abs(np.asarray(q, float) - start)) <= SAME_START_RAD)


def area(problems: Problems) -> tuple[np.ndarray, float, float]:
    """(s̄, R, y_min): the bar's centre stays within R of s̄, and at y ≥ y_min."""
    robot, scene = problems.robot, problems.scene
    model = robot.model
    shoulders, lengths, radii = [], [], []
    for arm in scene.arms:
        palm = robot.frame_id(arm.palm)
        joint = model.frames[palm].parentJoint
        chain = list(model.supports[joint][1:])
        shoulders.append(np.array(model.jointPlacements[chain[0]].translation[:2]))
        reach = sum(float(np.linalg.norm(model.jointPlacements[j].translation)) for j in chain[1:])
        lengths.append(reach + float(np.linalg.norm(model.frames[palm].placement.translation)))
        radii.append(robot.radius(link_of(robot, joint)) if robot.planar else scene.object_radius)
    return (shoulders[0] + shoulders[1]) / 2, min(lengths), scene.wall_y + max(radii)


class ReachMapBuilder:
    """A reach map being built from configuration q (support gamma), one solve a `step`."""

    def __init__(self, problems: Problems, q: np.ndarray, gamma: np.ndarray, spacing: float = SPACING):
        self.problems, self.spacing = problems, spacing
        self.start = np.asarray(q, float)
        self.nlp = problems.terminal("sqp").instance()
        centre, radius, y_min = area(problems)
        ev = problems.checker.evaluate(self.start, gamma, np.zeros(2))
        bar = ev.object[:2]
        # aligned on the bar, so that its own cell is centred on it
        nx = int(np.floor((radius + abs(centre[0] - bar[0])) / spacing))
        self.xs = bar[0] + spacing * np.arange(-nx, nx + 1)
        self.ys = bar[1] + spacing * np.arange(
            int(np.floor((y_min - bar[1]) / spacing)), int(np.ceil((centre[1] + radius - bar[1]) / spacing)) + 1
        )
        self.cells = {}
        for i, x in enumerate(self.xs):
            for j, y in enumerate(self.ys):
                c = np.array([x, y])
                self.cells[(i, j)] = Cell(c, bool(np.linalg.norm(c - centre) <= radius + 1e-9 and y >= y_min - 1e-9))
        self.root = min(self.cells, key=lambda ij: float(np.linalg.norm(self.cells[ij].centre - bar)))
        root = self.cells[self.root]
        x0 = self.nlp.start_x(self.start, gamma)
        root.solution = Solution(x0, self.start, np.asarray(gamma), 0.0, ev_rows(self, x0), x0 * 0, np.zeros(0), True, "", 0, 0.0)
        root.bar, root.error = bar, float(np.linalg.norm(bar - root.centre))
        self.queue, self.seen = deque([self.root]), {self.root}
        self.sweep: list | None = None
        self.seconds, self.solves = 0.0, 0

    def covers(self, q: np.ndarray) -> bool:
        """Whether this is the map of configuration q."""
        return same_start(self.start, q)

    @property
    def done(self) -> bool:
        return not self.queue and self.sweep is not None and not self.sweep

    def step(self) -> bool:
        """One terminal solve (or none, when the next cell needs none); False when the map is done
        or has taken its MAX_SOLVES."""
        if self.solves >= MAX_SOLVES:
            return False
        t0 = time.perf_counter()
        try:
            return self._step()
        finally:
            self.seconds += time.perf_counter() - t0

    def _step(self) -> bool:
        r_o = self.problems.scene.object_tolerance
        while self.queue:  # the wave outward
            here = self.cells[self.queue[0]]
            for n in self._neighbours(self.queue[0]):
                if n not in self.seen:
                    self.seen.add(n)
                    if here.solution is not None and here.error <= r_o:  # a cell with no safe plan is no base
                        self._attempt(n, self.queue[0])
                        self.queue.append(n)
                        return True
                    self.queue.append(n)
            self.queue.popleft()
        if self.sweep is None:  # the second sweep, nearest the bar first
            tol = self.problems.scene.goal_tolerance
            bar = self.cells[self.root].centre
            order = sorted(self.cells, key=lambda ij: float(np.linalg.norm(self.cells[ij].centre - bar)))
            self.sweep = [(ij, n) for ij in order if self.cells[ij].inside for n in self._neighbours(ij)]
            self.sweep = [(ij, n) for ij, n in self.sweep if self.cells[ij].error > tol]
        while self.sweep:
            ij, n = self.sweep.pop(0)
            cell, nb = self.cells[ij], self.cells[n]
            if cell.error > self.problems.scene.goal_tolerance and nb.solution is not None and nb.error <= r_o:
                if nb.error < cell.error and n != cell.parent:
                    self._attempt(ij, n)
                    return True
        return False

    def build(self) -> ReachMap:
        """Every step that is left: the finished map."""
        while self.step():
            pass
        return self.result()

    def result(self) -> ReachMap:
        scene = self.problems.scene
        error = np.full((len(self.xs), len(self.ys)), np.inf)
        verdict = np.full(error.shape, int(CellVerdict.NONE))
        for (i, j), c in self.cells.items():
            if c.solution is not None and c.inside:
                error[i, j] = c.error
                verdict[i, j] = (
                    CellVerdict.REACHED
                    if c.error <= scene.goal_tolerance
                    else (CellVerdict.SHORT if c.error <= scene.object_tolerance else CellVerdict.NONE)
                )
        solved = {ij: c for ij, c in self.cells.items() if c.solution is not None and c.inside}
        return ReachMap(self.xs, self.ys, verdict, error, self.start, self.seconds, self.solves, solved)

    def _neighbours(self, ij):
        i, j = ij
        for di, dj in ((1, 0), (-1, 0), (0, 1), (0, -1), (1, 1), (1, -1), (-1, 1), (-1, -1)):
            n = (i + di, j + dj)
            if n in self.cells and self.cells[n].inside:
                yield n

    def _attempt(self, ij, frm) -> None:
        problems, cell, base = self.problems, self.cells[ij], self.cells[frm]
        self.solves += 1
        terminal = Terminal(SETTLE_W_OBJECT, SETTLE_W_MOTION, 10.0, 2 * self.spacing)
        res = modes.solve(self.nlp, base.solution.q, cell.centre, base.solution, terminal=terminal, repeat_step=False)
        if not res.success:
            return
        ev = problems.checker.evaluate(res.q, res.gamma, cell.centre)
        if violations(problems.robot, problems.scene, ev, object_tolerance=10.0):
            return
        if ev.object_error < cell.error - 1e-4:
            cell.error, cell.solution, cell.bar, cell.parent = ev.object_error, res, ev.object[:2].copy(), frm
            cell.route = (*base.route, (cell.centre, res))


def ev_rows(rmap: ReachMapBuilder, x: np.ndarray) -> np.ndarray:
    """The terminal NLP's rows at x from the start: what a warm start reads φ from."""
    return rmap.nlp.rows(x, rmap.start, np.zeros(2), terminal=Terminal(SETTLE_W_OBJECT, SETTLE_W_MOTION, 10.0, 1.0))
