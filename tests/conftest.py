import pytest

from planner.model import load_robot
from planner.nlp import Options
from planner.plan import Planner
from planner.report import plan_document
from planner.scene import load_scene


@pytest.fixture(scope="session")
def scene():
    return load_scene("paper")


@pytest.fixture(scope="session")
def robot(scene):
    return load_robot(scene.robot)


@pytest.fixture(scope="session")
def planner(robot, scene):
    return Planner(robot, scene, Options(solver="sqp"))


@pytest.fixture(scope="session")
def paper_plan(planner):
    return plan_document(planner, planner.plan())
