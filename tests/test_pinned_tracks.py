"""Pinned tracks: the paper's 8 algorithms under ``paper`` and ``fair`` give the same numbers.

Each case tracks frames 0-2 of ``builtin-v3-small/S1_walking`` (suite version 3, frozen under
its versioned name; 39 DOF, 300 evaluations a frame, seed 7) and compares the per-frame
``error_mm`` (eq. 20) and ``fitness`` of the estimate with the values recorded on commit
30e69b0, before the tracking loop and the fitness kernel were made faster
(docs/performance.md). The values are stored as ``float.hex`` strings.

The fitness is computed from integer pixel counts and must match exactly: one pixel's
difference, or any change in the numbers an optimizer is fed (the order or number of random
draws, pycma's inputs), moves it. ``error_mm`` is compared with a relative tolerance of 1e-12,
which only absorbs last-digit differences of the marker arithmetic between CPUs; a different
estimate moves it by far more.
"""

from __future__ import annotations

import numpy as np
import pytest

from mocap_gym import get_sequence, track

PINNED = [
    (
        "paper",
        "apf",
        ("0x1.5c52cbae2e80fp+6", "0x1.2ad60813ca715p+6", "0x1.4e1f6f561db1bp+6"),
        ("0x1.03ab48c6474b8p-2", "0x1.8ae377fb0bef1p-3", "0x1.9491ca9c3050fp-3"),
    ),
    (
        "paper",
        "psapf",
        ("0x1.3dfe6361baab5p+6", "0x1.cdd693d642910p+7", "0x1.e3579e10a9945p+7"),
        ("0x1.a10b182c6ae62p-3", "0x1.5ba8d3e1feeb4p-2", "0x1.60c23e9af31eep-2"),
    ),
    (
        "paper",
        "cmaes",
        ("0x1.254d32cf91c9cp+7", "0x1.8c596abe8149cp+7", "0x1.6a3546eeea51dp+7"),
        ("0x1.42251f7f152ebp-2", "0x1.2fff63402eff3p-2", "0x1.11e0df5c5268ap-2"),
    ),
    (
        "paper",
        "de",
        ("0x1.5b03ecc9355e7p+7", "0x1.b4d9a743e3642p+7", "0x1.14dc96104240ep+7"),
        ("0x1.280e126ac70fap-2", "0x1.3e00ae176525fp-2", "0x1.0920cea07cd90p-2"),
    ),
    (
        "paper",
        "pso",
        ("0x1.7e9feedd99c5ap+6", "0x1.1d5d2afd48e27p+7", "0x1.19933fe745886p+7"),
        ("0x1.9fac049ef2f66p-3", "0x1.1c039113b2847p-2", "0x1.0f8a729d72434p-2"),
    ),
    (
        "paper",
        "h-cmaes",
        ("0x1.1c74e60378166p+3", "0x1.f8e9b2f1bd5cdp+4", "0x1.a747e1d11bd19p+5"),
        ("0x1.cf8e7abc75650p-5", "0x1.a37fb886f21bap-4", "0x1.65233169e03e8p-3"),
    ),
    (
        "paper",
        "h-de",
        ("0x0.0p+0", "0x1.0af84b6a5920dp+5", "0x1.df4a7be95d80dp+5"),
        ("0x1.d4a66db8cca5cp-5", "0x1.b2c6a2f71d6a6p-4", "0x1.6a480cb4003d1p-3"),
    ),
    (
        "paper",
        "h-pso",
        ("0x1.94758d54aa411p+2", "0x1.b1568c0f04db4p+4", "0x1.7f28252f7049ap+5"),
        ("0x1.c6f73b1aac8f2p-5", "0x1.990e81cb6b752p-4", "0x1.310789e536552p-3"),
    ),
    (
        "fair",
        "apf",
        ("0x0.0p+0", "0x1.8329cc378e8fap+4", "0x1.bbf5f1ab9c487p+4"),
        ("0x1.d4a66db8cca5cp-5", "0x1.44245f18a69b7p-4", "0x1.81c7a4cf07744p-4"),
    ),
    (
        "fair",
        "psapf",
        ("0x0.0p+0", "0x1.a5918202bb69fp+4", "0x1.56cb7d80d4ad1p+5"),
        ("0x1.d4a66db8cca5cp-5", "0x1.7316235158663p-4", "0x1.f28fab227bbc6p-4"),
    ),
    (
        "fair",
        "cmaes",
        ("0x0.0p+0", "0x1.5b5b6452d6a3fp+4", "0x1.17612bc3517d1p+5"),
        ("0x1.d4a66db8cca5cp-5", "0x1.6cffc2452df09p-4", "0x1.a816fb35507dap-4"),
    ),
    (
        "fair",
        "de",
        ("0x0.0p+0", "0x1.13647bd56559ep+4", "0x1.5f76f36315563p+5"),
        ("0x1.d4a66db8cca5cp-5", "0x1.4c0aafa148ab7p-4", "0x1.f403747a76ed8p-4"),
    ),
    (
        "fair",
        "pso",
        ("0x0.0p+0", "0x1.e62bf696c5420p+4", "0x1.322617b1cc5dfp+5"),
        ("0x1.d4a66db8cca5cp-5", "0x1.964cb0b52bdd2p-4", "0x1.f60ce476cfc51p-4"),
    ),
    (
        "fair",
        "h-cmaes",
        ("0x1.fa7ed1bb87bb4p+2", "0x1.434b5139f8190p+4", "0x1.8a34d795f47f1p+4"),
        ("0x1.c09edcd5f992fp-5", "0x1.21a2e6a8765aap-4", "0x1.50acd3eb30559p-4"),
    ),
    (
        "fair",
        "h-de",
        ("0x1.2e1aafb14d980p+3", "0x1.133d070ae35eep+4", "0x1.859e0b369972bp+4"),
        ("0x1.c104f106ccb1cp-5", "0x1.0c4a2d14a39e2p-4", "0x1.3b98341886491p-4"),
    ),
    (
        "fair",
        "h-pso",
        ("0x1.563d84f6e8034p+1", "0x1.6ceab99d8372ap+4", "0x1.35ab4d5967a15p+5"),
        ("0x1.c8b8aa7883722p-5", "0x1.14f0d0e40882cp-4", "0x1.98411d87012eep-4"),
    ),
]


@pytest.fixture(scope="module")
def walking():
    return get_sequence("builtin-v3-small/S1_walking")


@pytest.mark.parametrize(("protocol", "algorithm", "error_mm", "fitness"), PINNED)
def test_track_is_pinned(walking, protocol, algorithm, error_mm, fitness):
    res = track(
        walking, algorithm, protocol=protocol, layout="39", budget=300, seed=7, frames=range(3)
    )
    want_f = np.array([float.fromhex(v) for v in fitness])
    want_e = np.array([float.fromhex(v) for v in error_mm])
    assert res.fitness.tolist() == want_f.tolist()
    np.testing.assert_allclose(res.error_mm, want_e, rtol=1e-12, atol=0)
