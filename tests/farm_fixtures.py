"""Real Mosquitto and PostgreSQL + PostGIS for the farm tests (farm/services.py): `mosquitto` is a
broker of a test's own, `postgres` one cluster for the session, `farm_db` the dsn of a fresh
PostGIS database per test. Where the binaries are missing they skip with the reason, and fail
instead where FARM_SERVICES_REQUIRED=1 (CI), so that CI cannot pass without running them."""
import os
from collections.abc import Iterator
from itertools import count

import pytest

from farm.services import Mosquitto, Postgres, ServiceUnavailable

_db_numbers = count(1)


def service_unavailable(e: ServiceUnavailable) -> None:
    if os.environ.get("FARM_SERVICES_REQUIRED") == "1":
        pytest.fail(f"FARM_SERVICES_REQUIRED=1 but {e}")
    pytest.skip(str(e))


@pytest.fixture
def mosquitto() -> Iterator[Mosquitto]:
    try:
        broker = Mosquitto()
    except ServiceUnavailable as e:
        service_unavailable(e)
    with broker:
        yield broker


@pytest.fixture(scope="session")
def postgres() -> Iterator[Postgres]:
    try:
        cluster = Postgres()
    except ServiceUnavailable as e:
        service_unavailable(e)
    with cluster:
        yield cluster


@pytest.fixture
def farm_db(postgres: Postgres) -> str:
    try:
        return postgres.create_database(f"farm_test_{next(_db_numbers)}")
    except ServiceUnavailable as e:
        service_unavailable(e)
        raise
