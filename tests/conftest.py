import pytest

from armscript.robot import load_robot


@pytest.fixture(scope="session")
def robot():
    return load_robot("openmanipulator-x")
