"""Shared fixtures: the default airframe, its trim and linear model, built once per session.

The artefact cache (designs, trims) of the whole session, and of every process it starts, is a
fresh temporary folder: each session computes what it needs once, and never reads a user's
cache nor writes into it. So is the ground-station link's state (parameters, missions).
"""

from __future__ import annotations

import os
import shutil
import tempfile

import pytest

from aircraft.registry import AirframeDescription, find_airframe
from aircraft.wing.linear import LinearModel, TrimPoint
from aircraft.wing.params import WingParams
from aircraft.wing.trim import linearise, trim_level
from common.artefact import CACHE_VARIABLE
from controller.gcs.bridge import STATE_VARIABLE

_CACHE = tempfile.mkdtemp(prefix="flightnode-test-cache-")
os.environ[CACHE_VARIABLE] = _CACHE
_STATE = tempfile.mkdtemp(prefix="flightnode-test-state-")
os.environ[STATE_VARIABLE] = _STATE


def pytest_sessionfinish(session, exitstatus) -> None:
    shutil.rmtree(_CACHE, ignore_errors=True)
    shutil.rmtree(_STATE, ignore_errors=True)


@pytest.fixture(scope="session")
def wing_airframe() -> AirframeDescription:
    return find_airframe("wing")


@pytest.fixture(scope="session")
def wing(wing_airframe: AirframeDescription) -> WingParams:
    return wing_airframe.params


@pytest.fixture(scope="session")
def wing_trim(wing: WingParams) -> TrimPoint:
    return trim_level(wing, 15.0)


@pytest.fixture(scope="session")
def wing_model(wing: WingParams, wing_trim: TrimPoint) -> LinearModel:
    return linearise(wing, wing_trim)
