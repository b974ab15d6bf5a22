"""The end-of-move correction's step rule (``runtime.settle_step``): the report's shrinking push,
which must never stall a joint that is still off."""

import numpy as np
from hypothesis import given, strategies as st

from armscript.robot.runtime import SETTLE_MAX_CORRECTION_TICKS, settle_step

errors = st.lists(st.integers(-60, 60), min_size=4, max_size=4).map(np.array)


@given(errors, st.floats(0.2, 1.0), st.integers(0, 3))
def test_a_joint_still_off_always_moves_its_aim_towards_the_target(err, share, tol):
    step = settle_step(err, share, tol)
    off = np.abs(err) > tol
    assert np.all(np.sign(step[off]) == np.sign(err[off])) and np.all(np.abs(step[off]) >= 1)
    assert np.all(np.abs(step) <= SETTLE_MAX_CORRECTION_TICKS)
    # never further than the error itself, past the first try's whole of it
    assert np.all(np.abs(step) <= np.maximum(np.abs(err), 1))


def test_two_ticks_off_at_a_fifth_of_the_error_still_moves_a_tick():
    # rint(2 * 0.2) is 0: a shrinking share alone would wait out the timeout two ticks short
    assert settle_step(np.array([2, -2, 1, 0]), 0.2, 1).tolist() == [1, -1, 0, 0]
    assert settle_step(np.array([30, -3, 1, 0]), 1.0, 1).tolist() == [SETTLE_MAX_CORRECTION_TICKS, -3, 1, 0]
