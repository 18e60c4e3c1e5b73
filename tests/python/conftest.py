import os

import numpy as np
import pytest

#: Property-test cases; raise with QUADPATH_PROPERTY_CASES=N.
PROPERTY_CASES = int(os.environ.get("QUADPATH_PROPERTY_CASES", "500"))


@pytest.fixture
def rng():
    return np.random.default_rng(12345)
