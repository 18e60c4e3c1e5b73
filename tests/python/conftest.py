import os

import numpy as np
import pytest

#: Property-test cases; raise with QUADPATH_PROPERTY_CASES=N.
PROPERTY_CASES = int(os.environ.get("QUADPATH_PROPERTY_CASES", "500"))


@pytest.fixture
def rng():
    return np.random.default_rng(12345)


@pytest.fixture(scope="session")
def dask_client():
    """A real Dask LocalCluster of 2 worker processes (quadpath.parallel.dask_client("local:2"): mutual TLS on
    127.0.0.1 with credentials made for the run), shared by the tests that compare cluster runs with serial ones."""
    pytest.importorskip("distributed")
    from quadpath import parallel

    client = parallel.dask_client("local:2")
    try:
        yield client
    finally:
        client.close()
