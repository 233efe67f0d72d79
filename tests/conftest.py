import pytest

from planner.nlp import Options
from planner.plan import Planner
from planner.report import plan_document
from planner.world import load_world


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
def planner(world):
    return Planner(world, Options(solver="sqp"))


@pytest.fixture(scope="session")
def paper_plan(planner):
    return plan_document(planner.world, planner.options, planner.plan())
