"""Puts tests/ on the import path, so that every test module can use tests/waiting.py,
and gives the OpenPLC toolchain (MatIEC built from OpenPLC's source) to the tests that
need it (and the real runtime built from the same source): they skip with the reason where OPENPLC_SOURCE is not set, and fail instead
where OPENPLC_REQUIRED=1 (CI), so that CI cannot pass without running them."""
import os

import pytest

from farm_fixtures import mosquitto, postgres, farm_db  # noqa: F401


def _skip_or_fail(reason):
    if reason is not None:
        if os.environ.get("OPENPLC_REQUIRED") == "1":
            pytest.fail(f"OPENPLC_REQUIRED=1 but {reason}")
        pytest.skip(reason)


@pytest.fixture(scope="session")
def openplc():
    from sim_plc.matiec import toolchain
    _skip_or_fail(toolchain.unavailable_reason())
    return toolchain.ensure()


@pytest.fixture(scope="session")
def openplc_runtime_build():
    """The real OpenPLC runtime and web server, built once per source into the cache."""
    from sim_plc.matiec import runtime
    _skip_or_fail(runtime.unavailable_reason())
    return runtime.ensure()

