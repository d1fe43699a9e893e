import os
import tempfile
from pathlib import Path

import pytest
from hypothesis import settings

# The plan cache of the tests (and of the processes they start) is their own, not the user's. The
# compiled kernels are kept apart, across sessions (their directory is named by the digest of the
# engine's source and numba's version, so an edit compiles afresh): each kind compiles at most once.
os.environ["RFNOC_CACHE_DIR"] = tempfile.mkdtemp(prefix="rfnoc-test-cache-")
os.environ.setdefault("NUMBA_CACHE_DIR", str(Path(tempfile.gettempdir()) / "rfnoc-test-kernels"))
# Every process a test starts imports the rfnoc the tests import (this checkout), wherever it runs: started
# in a page's or a test's own directory it would take the installed copy, whose kernels numba caches apart
# (by their source's path), and compile them all again (in CI, where rfnoc is installed, 80 s of the tests).
os.environ["PYTHONPATH"] = os.pathsep.join(
    [str(Path(__file__).resolve().parent.parent), *filter(None, [os.environ.get("PYTHONPATH")])]
)

from rfnoc.experiment import Prepared, prepare
from rfnoc.scenario import Scenario, load_scenario

# Property tests draw the same examples on every run, so a CI run cannot fail on a draw that the run
# before did not make; HYPOTHESIS_PROFILE=explore draws new ones (and many more) to search for bugs.
settings.register_profile("default", derandomize=True)
settings.register_profile("explore", derandomize=False, max_examples=2000)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "default"))

ROOT = Path(__file__).resolve().parent.parent
CONFIGS = ROOT / "rfnoc" / "scenarios"  # the shipped scenarios (package data)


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
