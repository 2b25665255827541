import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent))

from helpers import REPO, URDF_DIR  # noqa: F401  (re-exported for the tests)


@pytest.fixture
def rng():
    return np.random.default_rng(20240611)
