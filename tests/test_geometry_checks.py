"""check_geometry / check_indices: the whole-array fast path accepts exactly what the per-row
checks accept, and every failure still names what and how many (docs/loading.md, "Checks")."""

import numpy as np
import pytest

from texprep.errors import InputError
from texprep.geometry.validate import MAX_COORDINATE, check_geometry, check_indices

FACES = np.array([[0, 1, 2], [1, 2, 3]])


def _pos(dtype=np.float64):
    return np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0]], dtype)


@pytest.mark.parametrize("dtype", [np.float64, np.float32])
def test_finite_coordinates_up_to_the_limit_pass(dtype):
    pos = _pos(dtype)
    limit = dtype(MAX_COORDINATE) if dtype is np.float64 else np.float32(1e30)
    pos[3] = [limit, -limit, 0]
    check_geometry(pos, FACES, "m.obj")


@pytest.mark.parametrize(("value", "message"), [
    (np.nan, "1 vertices have NaN or infinite coordinates"),
    (np.inf, "1 vertices have NaN or infinite coordinates"),
    (-np.inf, "1 vertices have NaN or infinite coordinates"),
    (np.nextafter(MAX_COORDINATE, np.inf), "1 vertices have coordinates beyond"),
    (-np.nextafter(MAX_COORDINATE, np.inf), "1 vertices have coordinates beyond"),
])
def test_one_bad_coordinate_is_found_and_counted(value, message):
    pos = _pos()
    pos[2, 1] = value
    with pytest.raises(InputError, match=message):
        check_geometry(pos, FACES, "m.obj")


@pytest.mark.parametrize(("bad", "count"), [(-1, 1), (4, 1), (None, 0)])
def test_indices_past_either_end_are_counted(bad, count):
    faces = FACES.copy()
    if bad is not None:
        faces[1, 2] = bad
    if count:
        with pytest.raises(InputError, match=f"{count} faces refer to vertices that do not exist"):
            check_indices(faces, 4, "m.obj")
    else:
        check_indices(faces, 4, "m.obj")  # 3 = n - 1, the last valid index
