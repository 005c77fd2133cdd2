"""gfocli's one SIGINT/SIGTERM policy (:mod:`gfocli.interrupts`), with real signals sent to this process."""

from __future__ import annotations

import signal
import threading

import pytest

from gfocli.interrupts import SIGNALS, deferred, ignore_interrupts, interruptible


@pytest.fixture(autouse=True)
def restore_handlers():
    before = {s: signal.getsignal(s) for s in SIGNALS}
    yield
    for s, h in before.items():
        signal.signal(s, h)


@pytest.mark.parametrize("sig", SIGNALS, ids=["SIGINT", "SIGTERM"])
def test_a_signal_interrupts_once_then_later_ones_are_ignored(sig):
    with interruptible():
        with pytest.raises(KeyboardInterrupt, match=f"signal {int(sig)}"):
            signal.raise_signal(sig)
        for s in SIGNALS:  # the first one stopped the work: these must not cut short its saving
            signal.raise_signal(s)
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler  # the handlers are back
    assert signal.getsignal(signal.SIGTERM) is signal.SIG_DFL


def test_each_outermost_block_starts_afresh():
    for _ in range(2):
        with interruptible(), pytest.raises(KeyboardInterrupt):
            signal.raise_signal(signal.SIGTERM)


def test_a_deferred_block_holds_the_signal_until_it_ends():
    done = []
    with interruptible():
        with pytest.raises(KeyboardInterrupt):
            with deferred():
                signal.raise_signal(signal.SIGINT)
                done.append("written")  # the block goes on to its end
        assert done == ["written"]
        signal.raise_signal(signal.SIGINT)  # ignored: the held one was the interruption


def test_nested_deferred_blocks_raise_at_the_outer_end():
    with interruptible():
        with pytest.raises(KeyboardInterrupt):
            with deferred():
                with deferred():
                    signal.raise_signal(signal.SIGTERM)
                done = True  # the inner block's end does not raise
        assert done


def test_a_signal_held_by_a_block_that_does_not_raise_it_still_counts():
    """The last flush of a run: a signal during it is not raised, and later ones are ignored."""
    with interruptible():
        with deferred(raise_pending=False):
            signal.raise_signal(signal.SIGINT)
        signal.raise_signal(signal.SIGINT)
        signal.raise_signal(signal.SIGTERM)


def test_a_deferred_block_leaving_by_its_own_exception_keeps_it():
    with interruptible():
        with pytest.raises(ValueError):
            with deferred():
                signal.raise_signal(signal.SIGINT)
                raise ValueError("disk full")
        signal.raise_signal(signal.SIGINT)  # ignored: the process is already on its way out


def test_nested_blocks_share_one_state():
    """The CLI's block around a command and the run loop's own: one interruption for both."""
    with interruptible():
        handler = signal.getsignal(signal.SIGINT)
        with interruptible():
            assert signal.getsignal(signal.SIGINT) is handler
            with pytest.raises(KeyboardInterrupt):
                signal.raise_signal(signal.SIGTERM)
        assert signal.getsignal(signal.SIGINT) is handler  # the inner block's end keeps the outer policy
        signal.raise_signal(signal.SIGINT)  # ignored
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler


def test_ignore_interrupts_outlasts_the_block():
    with interruptible():
        ignore_interrupts()
    assert signal.getsignal(signal.SIGINT) is signal.SIG_IGN
    assert signal.getsignal(signal.SIGTERM) is signal.SIG_IGN


def test_off_the_main_thread_nothing_changes():
    seen = []

    def work():
        with interruptible(), deferred():
            seen.append(signal.getsignal(signal.SIGTERM))

    t = threading.Thread(target=work)
    t.start()
    t.join()
    assert seen == [signal.SIG_DFL]
