"""A requested stop (humads_pin.core.stop): recorded always, raised at once outside a deferred
block, at the block's end inside one, and checked between runs."""

from __future__ import annotations

import pytest

from humads_pin.core import stop


@pytest.fixture(autouse=True)
def _clear():
    stop.REQUESTED.clear()
    yield
    stop.REQUESTED.clear()


def test_the_handler_raises_and_records():
    with pytest.raises(KeyboardInterrupt):
        stop.handler(2, None)
    assert stop.REQUESTED.is_set()
    with pytest.raises(KeyboardInterrupt):
        stop.check()


def test_a_stop_inside_a_deferred_block_comes_at_its_end():
    done = []
    with pytest.raises(KeyboardInterrupt), stop.deferred():
        with stop.deferred():
            stop.handler(15, None)  # e.g. SIGTERM between a fork and recording its child
            done.append("inner")
        done.append("outer")  # the inner block's end does not raise: the outer one does
    assert done == ["inner", "outer"]


def test_nothing_requested_nothing_raised():
    with stop.deferred():
        pass
    stop.check()
