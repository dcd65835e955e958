import math

import numpy as np
import pytest

from acrocur.action import Action, ActionError, Piece, interpolate
from acrocur.action_space import ActionSpace


def _action():
    return Action(
        (Piece(0.1484123456789, 0.8, 197.64), Piece(0.12, -1 / 3, 790.5), Piece(0.0, 0.2, 197.64))
    )


def test_json_round_trip_is_exact():
    a = _action()
    assert Action.from_json(a.to_json()) == a


def test_bad_pieces_are_named():
    with pytest.raises(ActionError, match="piece 1: kp must not be negative"):
        Action((Piece(0.1, 0.0, 10.0), Piece(0.1, 0.0, -1.0)))
    with pytest.raises(ActionError, match="piece 0: needs duration, theta, kp"):
        Action.from_list([{"duration": 0.1, "theta": 0.0}])
    with pytest.raises(ActionError, match="not valid JSON"):
        Action.from_json("[{")


def test_interpolation_is_exact_at_its_ends_and_geometric_in_kp():
    a = _action()
    b = Action(tuple(Piece(p.duration * 2, p.theta + 0.5, p.kp * 4) for p in a.pieces))
    assert interpolate(a, b, 0.0) == a
    mid = interpolate(a, b, 0.5)
    assert mid.pieces[0].kp == pytest.approx(a.pieces[0].kp * 2)
    assert mid.pieces[1].theta == pytest.approx(a.pieces[1].theta + 0.25)


def test_unit_cube_round_trip():
    space = ActionSpace(3, (0.02, 0.4), (-1.5, 1.5), (15.0, 3000.0))
    rng = np.random.default_rng(42)
    for _ in range(20):
        x = rng.uniform(0, 1, space.dim)
        np.testing.assert_allclose(space.to_unit(space.from_unit(x)), x, atol=1e-12)
    a = space.from_unit(np.full(space.dim, 2.0))  # clipped into the cube
    assert a.pieces[0].duration == 0.4 and math.isclose(a.pieces[0].kp, 3000.0)
    assert a.pieces[-1].duration == 0.0
