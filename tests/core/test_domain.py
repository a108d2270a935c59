import pytest

from lipfit.domain import Box, load_domain, parse_domain
from lipfit.errors import LipfitError

from tests.helpers import BOX


def test_paper_box():
    spec = load_domain(BOX)
    assert spec.box.names == ("x1", "x2", "x3")
    assert spec.box.lower == (-2.0, -10.0, -2.0) and spec.box.upper == (2.0, 10.0, 2.0)
    assert spec.generator == "paper" and spec.noise == 0.0
    assert spec.box.vertices().shape == (8, 3)


@pytest.mark.parametrize(
    "doc, key",
    [
        ({"bounds": {"a": [1, 0]}}, "bounds.a"),
        ({"bounds": {"a": [0, 0]}}, "bounds.a"),
        ({"bounds": {"a": [0]}}, "bounds.a"),
        ({"bounds": {"a": ["x", 1]}}, "bounds.a"),
        ({"bounds": {"a": [0, float("inf")]}}, "bounds.a"),
        ({"bounds": {}}, "bounds"),
        ({"bounds": {"a": [0, 1]}, "noise": -1}, "noise"),
        ({"bounds": {"a": [0, 1]}, "generator": 3}, "generator"),
        ({"bounds": {"a": [0, 1]}, "colour": "red"}, "colour"),
        (["not", "a", "mapping"], "bounds"),
    ],
)
def test_errors_name_the_key(doc, key):
    with pytest.raises(LipfitError) as err:
        parse_domain(doc)
    assert key in str(err.value)


def test_bad_yaml(tmp_path):
    p = tmp_path / "bad.yaml"
    p.write_text("bounds: [unclosed\n")
    with pytest.raises(LipfitError, match="not valid YAML"):
        load_domain(p)


def test_yaml_tags_are_not_executed(tmp_path):
    p = tmp_path / "evil.yaml"
    p.write_text("bounds: !!python/object/apply:os.system ['echo pwned']\n")
    with pytest.raises(LipfitError):
        load_domain(p)


def test_box_contains_and_bounding():
    import numpy as np

    box = Box((0.0, 0.0), (1.0, 2.0))
    assert box.names == ("x1", "x2")
    assert box.contains(np.array([[0.5, 2.0], [1.1, 0.0]])).tolist() == [True, False]
    b = Box.bounding(np.array([[0.0, 1.0], [2.0, 1.0]]))
    assert b.lower[0] == 0.0 and b.upper[0] == 2.0 and b.lower[1] < 1.0 < b.upper[1]
