import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent))

REPO = Path(__file__).resolve().parent.parent
URDF_DIR = REPO / "urdf"


@pytest.fixture
def rng():
    return np.random.default_rng(20240611)
