import os
import tempfile
from pathlib import Path

import pytest

# The plan cache of the tests (and of the processes they start) is their own, not the user's.
os.environ["RFNOC_CACHE_DIR"] = tempfile.mkdtemp(prefix="rfnoc-test-cache-")

from rfnoc.experiment import Prepared, prepare
from rfnoc.scenario import Scenario, load_scenario

ROOT = Path(__file__).resolve().parent.parent
CONFIGS = ROOT / "configs"


@pytest.fixture(scope="session")
def paper() -> Scenario:
    return load_scenario(CONFIGS / "paper.yaml")


@pytest.fixture(scope="session")
def paper_prepared(paper: Scenario) -> Prepared:
    return prepare(paper)


def scenario_dict(name: str = "paper") -> dict:
    """A config file's contents as a dict, to modify and re-validate in tests."""
    import yaml

    return yaml.safe_load((CONFIGS / f"{name}.yaml").read_text())
