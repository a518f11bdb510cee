import os
import sys

import pytest

sys.path.insert(0, os.path.dirname(__file__))  # tests/_history.py and other test helpers


@pytest.fixture(params=["compiled", "numpy"])
def kernel(request):
    """Run the test twice: on the compiled kernels (numba) and on the numpy code (the reference).

    The one switch :func:`mbkin._kernels.use` forces every kernel (robot tree and
    constraints) for the test's duration. "compiled" imports the kernels whatever
    ``MBKIN_NUMBA`` says and fails if numba is broken (numba is a dependency: no
    skip). Parametrize indirectly (``indirect=["kernel"]``) to run one side only.
    """
    from mbkin import _kernels

    with _kernels.use(request.param):
        yield request.param


@pytest.fixture(scope="session", autouse=True)
def _mbkin_cache_dir(tmp_path_factory):
    """mbkin's per-user cache (the C++ anchor of ``mbkin bench``) in a temporary folder.

    Tests never write into the home directory, and the anchor compiles once per session
    (``tests/test_anchor.py`` and ``mbkin bench --quick`` share the build).
    """
    old = os.environ.get("MBKIN_CACHE_DIR")
    os.environ["MBKIN_CACHE_DIR"] = str(tmp_path_factory.mktemp("mbkin-cache"))
    yield
    if old is None:
        os.environ.pop("MBKIN_CACHE_DIR", None)
    else:
        os.environ["MBKIN_CACHE_DIR"] = old
