import pytest


@pytest.fixture(scope="session", autouse=True)
def single_threaded_blas():
    """The GP matrices here are small: BLAS threads only contend, badly on a shared machine."""
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:
        yield
        return
    with threadpool_limits(1):
        yield
