"""Fixtures for the ``wbc`` tests; the helper functions live in ``wbc_testing``."""

from __future__ import annotations

import numpy as np
import pytest
from wbc_testing import NOMINAL_COM_M, NOMINAL_FEET_M

import wbc


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(20240601)


@pytest.fixture
def standing_state() -> wbc.RigidBodyState:
    """Level, at rest, CoM centred 0.5 m above two feet 0.2 m apart."""
    return wbc.RigidBodyState(NOMINAL_COM_M, np.zeros(3), np.eye(3), np.zeros(3), NOMINAL_FEET_M)
