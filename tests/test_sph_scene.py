import pytest

from pipeline.errors import SceneError
from pipeline.sph import Scene, load_scene


def test_toml_scene_round_trip(tmp_path):
    f = tmp_path / "s.toml"
    f.write_text('kernel = "wendland_c2"\nh = 1.3\nterms = ["pressure"]\n[domain]\nbox = [0, 10, 0, 20]\n'
                 'boundary = ["periodic", "wall"]\n')
    s = load_scene(f)
    assert s.kernel == "wendland_c2" and s.box == (0.0, 10.0, 0.0, 20.0)
    assert s.boundary == ("periodic", "wall") and s.terms == ("pressure",)


@pytest.mark.parametrize("text, message", [
    ('h = 1\nkernel = "sinc"', "scene field 'kernel' is 'sinc'"),
    ("h = 0", "scene field 'h' must be a positive"),
    ('h = 1\nterms = ["gravity"]', "unknown term 'gravity'"),
    ('h = 1\nterms = ["viscous_stress"]', "mu = 0"),
    ("h = 1\nfoo = 3", "unknown scene field"),
    ("kernel = 'gaussian'", "'h' .* is required"),
    ("h = 1\n[domain]\nbox = [0, -1, 0, 1]", "is empty"),
    ("h = 1\n[domain]\nbox = [0, 4, 0, 10]\nboundary = ['periodic', 'open']", "at least 6h"),
    ("h = = 1", "not valid TOML"),
])
def test_bad_scenes_give_one_line_errors(tmp_path, text, message):
    f = tmp_path / "bad.toml"
    f.write_text(text)
    with pytest.raises(SceneError, match=message) as e:
        load_scene(f)
    assert "\n" not in str(e.value)


def test_missing_scene_file():
    with pytest.raises(SceneError, match="does not exist"):
        load_scene("/nonexistent/scene.toml")


def test_huge_box_is_refused_before_allocation():
    with pytest.raises(SceneError, match="neighbour cells"):
        Scene(h=1e-3, box=(0, 1e3, 0, 1e3))
