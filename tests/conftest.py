"""Shared test policy (STYLE 8): every test runs under a timeout (pytest-timeout, see
pyproject) and async tests must not leak tasks."""

from __future__ import annotations

import asyncio
import os
from collections.abc import AsyncIterator

import pytest
from hypothesis import settings

# Two shared cores: wall-clock deadlines per example would make property tests flaky.
# In CI (CI=true) examples are derandomized so a green run is reproducible; locally they
# explore freely and hypothesis keeps failing examples in .hypothesis/.
settings.register_profile("dev", deadline=None)
settings.register_profile("ci", deadline=None, derandomize=True, print_blob=True)
settings.load_profile("ci" if os.environ.get("CI") else "dev")


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    """Tests marked ``integration`` run real processes against each other in real time on
    two shared cores, where a scheduler stall of tens of ms can cost a deadline that the
    code under test handles correctly. They get two reruns (pytest-rerunfailures), shown as
    ``R`` in the report; every other test must pass first time."""
    for item in items:
        if item.get_closest_marker("integration") is not None:
            item.add_marker(pytest.mark.flaky(reruns=2, reruns_delay=1))


@pytest.fixture(autouse=True)
async def _no_leaked_tasks() -> AsyncIterator[None]:
    """Fail an async test that leaves tasks running on its loop."""
    try:
        loop = asyncio.get_running_loop()
    except RuntimeError:  # pragma: no cover - sync test
        yield
        return
    before = set(asyncio.all_tasks(loop))
    yield
    await asyncio.sleep(0)
    leaked = [
        t for t in asyncio.all_tasks(loop) - before
        if not t.done() and t is not asyncio.current_task()
    ]
    for t in leaked:
        t.cancel()
    assert not leaked, f"test leaked tasks: {leaked!r}"
