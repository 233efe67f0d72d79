"""The worlds and planners the tests share, and the tiers the tests run in.

Tiers, as pytest markers (registered in pyproject.toml; --strict-markers refuses any other):
- system: real processes on 127.0.0.1, every test under tests/system;
- browser: a real headless Chromium, every test that asks for the `chromium` fixture;
- valkyrie: NASA's Valkyrie through its URDF, every test that asks for a `valkyrie*` fixture;
- slow: all of those, and the tests marked slow where they are (seconds each).
`make check` runs what is not slow; `make test` runs everything.

The planners are built once a session (a Valkyrie NLP costs seconds to build) and each
test gets one `fresh` (tests.planners), so no outcome depends on the tests before it.
"""

from pathlib import Path

import pytest

from planner.nlp import Options
from planner.physics import CONTROLLERS
from planner.planning import Planner
from planner.report import plan_document
from planner.world import load_world
from tests.planners import fresh

TESTS = Path(__file__).resolve().parent
VALKYRIE_FIXTURES = {"valkyrie", "valkyrie_world", "valkyrie_planner", "valkyrie_compiled"}


def pytest_collection_modifyitems(config, items):
    for item in items:
        folder = Path(str(item.fspath)).resolve().relative_to(TESTS).parts[0]
        tiers = set()
        if folder == "system":
            tiers.add("system")
        if "chromium" in item.fixturenames:
            tiers.add("browser")
        if VALKYRIE_FIXTURES & set(item.fixturenames) or item.get_closest_marker("valkyrie"):
            tiers.add("valkyrie")
        if tiers:
            tiers.add("slow")
        for tier in sorted(tiers):
            item.add_marker(getattr(pytest.mark, tier))


@pytest.fixture(scope="session")
def world():
    return load_world("paper")


@pytest.fixture(scope="session")
def scene(world):
    return world.scene


@pytest.fixture(scope="session")
def robot(world):
    return world.robot


@pytest.fixture(scope="session")
def paper_planner(world):
    return Planner(world, Options(solver="sqp"))


@pytest.fixture
def planner(paper_planner):
    """The paper scene's planner, fresh."""
    return fresh(paper_planner)


@pytest.fixture(scope="session", params=CONTROLLERS)
def paper_plan(request, world):
    """plan.json of the paper's path, by each torque law: the paper's facts hold with either."""
    if request.param == "equilibrium":
        planner = fresh(request.getfixturevalue("paper_planner"))
    else:
        planner = Planner(world, Options(solver="sqp", controller=request.param))
    return plan_document(planner.world, planner.options, planner.plan())


@pytest.fixture(scope="session")
def valkyrie_world():
    pytest.importorskip("rtbdata", reason="Valkyrie's URDF comes with the optional extra: pip install '.[valkyrie]'")
    return load_world("valkyrie")


@pytest.fixture(scope="session")
def valkyrie_planner(valkyrie_world):
    """Valkyrie's planner, one a session: module fixtures take it `fresh` (tests.planners)."""
    return Planner(valkyrie_world, Options(solver="sqp"))


@pytest.fixture(scope="session")
def valkyrie_compiled(valkyrie_planner):
    """Valkyrie's world, its NLPs compiled into the cache first (the waypoint's and the terminal's: 100 s
    and more each, cold): a process a test starts then loads them in seconds, inside its start-up timeout,
    whichever test ran before it."""
    valkyrie_planner.problems.terminal("sqp")
    return valkyrie_planner.world


@pytest.fixture
def valkyrie(valkyrie_planner):
    """Valkyrie's planner, fresh."""
    return fresh(valkyrie_planner)
