"""Shared fixtures: the default airframe, its trim and linear model, built once per session."""

from __future__ import annotations

import pytest

from aircraft.airframe import Airframe, load_airframe
from aircraft.trim import LinearModel, TrimPoint, linearise, trim_level


@pytest.fixture(scope="session")
def wing() -> Airframe:
    return load_airframe("wing")


@pytest.fixture(scope="session")
def wing_trim(wing: Airframe) -> TrimPoint:
    return trim_level(wing, 15.0)


@pytest.fixture(scope="session")
def wing_model(wing: Airframe, wing_trim: TrimPoint) -> LinearModel:
    return linearise(wing, wing_trim)
