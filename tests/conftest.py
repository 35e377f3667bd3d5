"""Shared fixtures: a tiny synthetic sequence rendered with the fast backend (no GL needed)."""

from __future__ import annotations

import pytest

from mocap_gym_testkit import make_toy_sequence


@pytest.fixture(scope="session")
def toy_sequence():
    return make_toy_sequence()
