"""Planning: the waypoints of a path or of a goal, each solved and checked, and the stream between them.

- `Planner`: plans the scene's path (`plan`) or the supervisor's goal (`plan_goal`);
- `Plan`, `Waypoint`, `WaypointStatus`, `Phase`, `Binding`: what a plan is, typed;
- `Problems`: the NLPs of one world, each built on first need; `cascade`: the order they answer in;
- the settle phase (`settle_phase`) and what holds the bar back (`what_binds`);
- `ReachMapBuilder`, `ReachMap`, `CellVerdict`: where the bar can be put from here;
- `closest_point`: the best any motion could do, the benchmark's reference;
- `Question`, `canonical`: what a plan was asked, as a digest that is the same for the same question;
- the stream: `segment_times`, `phase_at`, `interpolate`, `stream_phase`, `stream_length`, and `between`.
"""

from planner.planning import cascade
from planner.planning.binding import what_binds
from planner.planning.closest import Closest, closest_point
from planner.planning.planner import MAX_BRIDGES, Planner
from planner.planning.problems import Problems
from planner.planning.question import Question, canonical
from planner.planning.reach import SPACING, CellVerdict, ReachMap, ReachMapBuilder, same_start
from planner.planning.results import Binding, Phase, Plan, Waypoint, WaypointStatus
from planner.planning.settle import Settled, settle_phase
from planner.planning.stream import (
    FIRST_SEGMENT_MIN,
    SEGMENT_SAMPLES,
    Gap,
    between,
    interpolate,
    phase_at,
    segment_times,
    stream_length,
    stream_phase,
)

__all__ = [
    "FIRST_SEGMENT_MIN",
    "MAX_BRIDGES",
    "SEGMENT_SAMPLES",
    "SPACING",
    "Binding",
    "CellVerdict",
    "Closest",
    "Gap",
    "Phase",
    "Plan",
    "Planner",
    "Problems",
    "Question",
    "ReachMap",
    "ReachMapBuilder",
    "Settled",
    "Waypoint",
    "WaypointStatus",
    "between",
    "canonical",
    "cascade",
    "closest_point",
    "interpolate",
    "phase_at",
    "same_start",
    "segment_times",
    "settle_phase",
    "stream_length",
    "stream_phase",
    "what_binds",
]
