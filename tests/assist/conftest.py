"""The solver's compiled kernels are built (or loaded from numba's disk cache) once before
these tests, so that no test's first search is cut off at ``MAX_SOLVE_SECONDS`` by the
compiler on a fresh checkout."""

import numpy as np
import pytest

from assist.shortest_path import solve


@pytest.fixture(autouse=True, scope="session")
def compiled_solver() -> None:
    flow = np.zeros((6, 8, 8, 2), np.float32)
    solve(flow, (0, 1, 1), (6, 5, 5))
