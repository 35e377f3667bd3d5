"""Tracked motion as TRC and C3D marker files: round trips, units, names, bad arguments."""

from __future__ import annotations

import io
import warnings
from types import SimpleNamespace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mocap_gym.body.mesh import load_body
from mocap_gym.body.skeleton import MARKERS
from mocap_gym.datasets.formats.c3d import read_c3d, write_c3d
from mocap_gym.tracking.export import export_c3d, export_trc, marker_trajectories, read_trc


def _markers(t: int = 9, seed: int = 0) -> np.ndarray:
    """Random marker trajectories (t, 15, 3) mm with one unknown marker."""
    rng = np.random.default_rng(seed)
    m = rng.uniform(-3000, 3000, (t, len(MARKERS), 3))
    m[min(3, t - 1), 4] = np.nan
    return m


def test_trc_round_trip_to_a_micrometre(tmp_path):
    m = _markers()
    p = export_trc(tmp_path / "walk.trc", m, fps=60.0)
    lines = p.read_text().splitlines()
    assert lines[0].split("\t")[:3] == ["PathFileType", "4", "(X/Y/Z)"]
    header = dict(zip(lines[1].split("\t"), lines[2].split("\t"), strict=True))
    assert header["Units"] == "mm" and header["NumMarkers"] == "15" and header["NumFrames"] == "9"
    back = read_trc(p)
    assert back.names == MARKERS and back.units == "mm" and back.rate == 60.0
    np.testing.assert_array_equal(back.frames, np.arange(1, 10))
    np.testing.assert_allclose(back.times, np.arange(9) / 60.0, atol=1e-6)
    assert np.isnan(back.markers[3, 4]).all() and np.isfinite(back.markers[3, 5]).all()
    ok = np.isfinite(m)
    np.testing.assert_allclose(back.markers[ok], m[ok], atol=1e-3, rtol=0)


def test_c3d_round_trip_through_the_library(tmp_path):
    import c3d

    m = _markers()
    p = export_c3d(tmp_path / "walk.c3d", m, fps=60.0, first_frame=7)
    back = read_c3d(p)
    assert back.labels == MARKERS and back.rate == 60.0 and back.first_frame == 7
    assert np.isnan(back.points[3, 4]).all() and back.residuals[3, 4] == -1
    ok = np.isfinite(m)
    np.testing.assert_allclose(back.points[ok], m[ok], atol=1e-3, rtol=0)
    # and with the library alone (no layer of ours): labels, units, frames, coordinates
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        reader = c3d.Reader(io.BytesIO(p.read_bytes()))
        raw = np.stack([pts for _, pts, _ in reader.read_frames()])
    assert [s.strip() for s in reader.point_labels] == list(MARKERS)
    assert reader.get("POINT:UNITS").string_value.strip() == "mm"
    assert raw.shape == (9, 15, 5) and raw[3, 4, 3] == -1
    np.testing.assert_allclose(raw[..., :3][ok.all(-1)], m[ok.all(-1)], atol=1e-3, rtol=0)


def test_poses_and_track_results_export_the_model_markers(tmp_path):
    body = load_body("model")
    poses = np.repeat(body.rest_pose()[None], 4, axis=0)
    poses[:, 0] += np.arange(4) * 25.0  # walk 25 mm per frame along x
    expected = body.markers(poses)
    result = SimpleNamespace(poses=poses)  # anything with .poses, like TrackResult
    np.testing.assert_allclose(marker_trajectories(result, body), expected)
    with pytest.raises(ValueError, match=r"body .* is needed"):
        marker_trajectories(result)
    export_trc(tmp_path / "a.trc", result, 30.0, body=body)
    export_c3d(tmp_path / "a.c3d", poses, 30.0, body=body)
    np.testing.assert_allclose(read_trc(tmp_path / "a.trc").markers, expected, atol=1e-6)
    np.testing.assert_allclose(read_c3d(tmp_path / "a.c3d").points, expected, atol=1e-3)


def test_y_up_turns_z_up_into_opensim_axes(tmp_path):
    m = _markers(3)
    back = read_trc(export_trc(tmp_path / "y.trc", m, 100.0, y_up=True)).markers
    ok = np.isfinite(m[..., 0])
    np.testing.assert_allclose(
        back[ok], np.stack([m[..., 0], m[..., 2], -m[..., 1]], -1)[ok], atol=1e-6
    )


def test_custom_names_and_marker_count(tmp_path):
    m = _markers(2)[:, :2]
    export_trc(tmp_path / "two.trc", m, 50.0, names=["A", "B"])
    assert read_trc(tmp_path / "two.trc").names == ("A", "B")
    write_c3d(tmp_path / "two.c3d", m, ["A", "B"], 50.0)
    assert read_c3d(tmp_path / "two.c3d").labels == ("A", "B")


@pytest.mark.parametrize("export", [export_trc, export_c3d])
@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"fps": 0.0}, r"fps \(Hz\) must be positive"),
        ({"fps": float("nan")}, r"fps \(Hz\) must be finite"),
        ({"fps": True}, r"fps \(Hz\) must be numeric .*bool"),
        ({"fps": "60"}, r"fps \(Hz\) must be numeric .*str"),
        ({"names": MARKERS[:14]}, "15 markers need 15 names, got 14"),
        ({"names": (*MARKERS[:14], "pelvis")}, "must be distinct"),
        ({"names": (*MARKERS[:14], "left knee")}, "without spaces"),
        ({"first_frame": 0}, "first_frame must be an integer >= 1"),
    ],
)
def test_bad_export_arguments(tmp_path, export, kwargs, message):
    args = {"fps": 60.0, "names": MARKERS} | kwargs
    with pytest.raises(ValueError, match=message):
        export(tmp_path / "x", _markers(2), args.pop("fps"), **args)


@pytest.mark.parametrize("export", [export_trc, export_c3d])
def test_bad_marker_arrays(tmp_path, export):
    m = _markers(2)
    m[1, 2, 0] = np.inf
    with pytest.raises(ValueError, match=r"markers \(mm\) must be finite or NaN"):
        export(tmp_path / "x", m, 60.0)
    with pytest.raises(ValueError, match=r"markers \(mm\) must be numeric .*complex"):
        export(tmp_path / "x", _markers(2).astype(complex), 60.0)
    with pytest.raises(ValueError, match=r"must have shape \(N, N, 3\)"):
        export(tmp_path / "x", np.zeros((2, 15)), 60.0)


@settings(max_examples=25, deadline=None)
@given(
    t=st.integers(1, 6),
    n=st.integers(1, 4),
    scale=st.sampled_from([1.0, 100.0, 5000.0]),
    seed=st.integers(0, 2**16),
)
def test_trc_and_c3d_round_trips_hold_for_any_shape(tmp_path_factory, t, n, scale, seed):
    rng = np.random.default_rng(seed)
    m = rng.uniform(-scale, scale, (t, n, 3))
    m[rng.random((t, n)) < 0.2] = np.nan
    m[np.all(m == 0, axis=-1)] = 1.0  # an exact origin reads as invalid in C3D (zero_is_invalid)
    d = tmp_path_factory.mktemp("rt")
    names = [f"m{i}" for i in range(n)]
    trc = read_trc(export_trc(d / "a.trc", m, 120.0, names=names)).markers
    c3d_points = read_c3d(export_c3d(d / "a.c3d", m, 120.0, names=names)).points
    for back in (trc, c3d_points):
        np.testing.assert_array_equal(np.isnan(back), np.isnan(m))
        ok = np.isfinite(m)
        np.testing.assert_allclose(back[ok], m[ok], atol=1e-3, rtol=0)
