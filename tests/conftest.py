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


@pytest.fixture(autouse=True, scope="session")
def _kernels_loaded():
    """Load (or compile) the compiled tree kernel before any test, so that a test that does not
    force a side gets the compiled kernel on every call: without this the first calls of a
    session would run on numpy while ``_kernels.prefetch`` compiles in the background."""
    from mbkin import _kernels

    _kernels.compiled("tree")
    yield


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


@pytest.fixture(autouse=True)
def _background_compiles_done():
    """Let mbkin's background kernel compiles finish before each test starts.

    numba compiles inside ``warnings.catch_warnings()``, which swaps the process-wide warning
    state and is not thread-safe: a compile on a background thread (``_kernels.prefetch``)
    while a test records warnings (``pytest.warns``) can restore the state under it and lose
    the warning. Threads a test starts itself are not waited for.
    """
    import threading

    for th in threading.enumerate():
        if th.name.startswith("mbkin-compile-") and th is not threading.current_thread():
            th.join()
    yield
