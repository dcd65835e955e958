from pathlib import Path

import pytest

from acrocur import morphology
from acrocur.morphology import MorphologyError

SHIPPED = ["C1", "C2", "C3", "C4", "C5"]


def test_every_shipped_body_loads_with_its_name():
    assert set(SHIPPED) <= set(morphology.known_names())
    for name in SHIPPED:
        m = morphology.resolve(name)
        assert m.name == name
        assert len(m.digest) == 16


def test_c1_is_the_papers_canonical_acrobot(c1):
    assert (c1.body.length, c1.leg.length, c1.foot.length) == (0.6, 0.6, 0.3)
    assert (c1.body.mass, c1.leg.mass, c1.foot.mass) == (5.0, 5.0, 1.0)
    assert c1.ankle is None


def test_variants_differ_from_c1_where_the_paper_says(c1):
    c2, c3, c4, c5 = (morphology.resolve(n) for n in SHIPPED[1:])
    assert c2.leg.length < c1.leg.length
    assert c3.ankle is not None and c3.ankle.stiffness > 0
    assert c4.body.mass == 2 * c1.body.mass
    assert c5.foot.length < c1.foot.length


def test_names_resolve_case_insensitively_and_by_path(c1):
    assert morphology.resolve("c1") == c1
    by_path = morphology.resolve(str(morphology.shipped_dir() / "c1.toml"))
    assert by_path.digest == c1.digest


def test_digest_follows_the_values_not_the_file_bytes(tmp_path, c1):
    text = Path(c1.source).read_text()
    (tmp_path / "same.toml").write_text("# a comment\n" + text)
    assert morphology.load_file(tmp_path / "same.toml").digest == c1.digest
    (tmp_path / "heavier.toml").write_text(text.replace("mass = 5.0", "mass = 5.5", 1))
    assert morphology.load_file(tmp_path / "heavier.toml").digest != c1.digest


def test_unknown_name_lists_the_known_ones():
    with pytest.raises(MorphologyError, match="unknown body 'C9'.*C1.*C5"):
        morphology.resolve("C9")


def _edited(tmp_path, c1, old, new) -> Path:
    text = Path(c1.source).read_text()
    assert old in text
    path = tmp_path / "bad.toml"
    path.write_text(text.replace(old, new, 1))
    return path


@pytest.mark.parametrize(
    ("old", "new", "message"),
    [
        ("mass = 5.0        # kg\nradius = 0.04", "radius = 0.04", r"field leg\.mass is missing"),
        ("[contact]\n", "[contact]\ncolour = 3\n", r"unknown field contact\.colour"),
        ("mass = 5.0", "mass = -5.0", r"field leg\.mass must be positive"),
        ("length = 0.6", "length = -0.6", r"field leg\.length must be positive"),
        ("length = 0.6", 'length = "long"', r"field leg\.length must be a number"),
        ("range = [-2.6, 2.6]", "range = [2.6, -2.6]", r"field hip\.range must have lo < hi"),
        ("length = 0.3 ", "length = 0.04 ", r"foot\.length .* must exceed"),
        ('name = "C1"', 'name = "C1"\nwings = 2', r"unknown field 'wings'"),
    ],
)
def test_bad_body_files_name_the_file_and_field(tmp_path, c1, old, new, message):
    path = _edited(tmp_path, c1, old, new)
    with pytest.raises(MorphologyError, match=message) as err:
        morphology.load_file(path)
    assert str(path) in str(err.value)


def test_a_missing_section_is_named(tmp_path, c1):
    path = _edited(tmp_path, c1, "[contact]\nfriction = 1.0\ntimeconst = 0.002", "")
    with pytest.raises(MorphologyError, match=r"section \[contact\] is missing"):
        morphology.load_file(path)


def test_not_toml_is_named(tmp_path):
    path = tmp_path / "broken.toml"
    path.write_text("name = \n")
    with pytest.raises(MorphologyError, match="not valid TOML"):
        morphology.load_file(path)
