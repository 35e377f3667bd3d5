"""The datasets package's layout: the scene renderer lives with the GL code, a sequence folder
is a grid sequence. (The removed flat module paths: tests/test_public_names.py.)"""


def test_the_scene_renderer_lives_with_the_gl_code():
    import subprocess
    import sys

    from mocap_gym.datasets.synthetic import scene
    from mocap_gym.rendering import scene_gl

    assert scene_gl.SceneRenderer.__module__ == "mocap_gym.rendering.scene_gl"
    # one import path: the scene module does not re-export the renderer
    assert not hasattr(scene, "SceneRenderer") and not hasattr(scene, "Background")
    # the rendering floor does not reach up into datasets
    code = (
        "import sys, mocap_gym.rendering.scene_gl; "
        "print(any(m.startswith('mocap_gym.datasets') for m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


def test_a_sequence_folder_is_a_grid_sequence(tmp_path, monkeypatch):
    """A folder in the on-disk format (a custom recording) names a sequence by its path; a
    folder without meta.json is a clear problem, not an unknown name."""
    from mocap_gym.bench.grid import Grid
    from mocap_gym.datasets.formats.disk_write import save_sequence
    from mocap_gym.datasets.resolver import expand_sequence, load_source

    from mocap_gym_testkit import make_toy_sequence

    folder = tmp_path / "walk"
    save_sequence(make_toy_sequence(2), folder)
    refs, problem = expand_sequence(str(folder))
    assert problem is None and refs == [(str(folder.resolve()), "walk", f"dir:{folder.resolve()}")]
    seq = load_source(refs[0][2])
    assert len(seq) == 2
    monkeypatch.chdir(tmp_path)
    assert expand_sequence("./walk")[0] == refs  # relative paths resolve to the same ref
    grid = Grid(algorithms=["apf"], layouts=["39"], budgets=[20], sequences=[str(folder)], seeds=1)
    assert [r.sequence for r in grid.runs()] == ["walk"]
    (tmp_path / "empty").mkdir()
    refs, problem = expand_sequence(str(tmp_path / "empty"))
    assert refs == [] and "has no meta.json" in problem
