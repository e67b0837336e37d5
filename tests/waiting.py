"""Waiting for something a real server or thread does, without a fixed sleep."""
import time


def wait_for(predicate, timeout: float = 5.0, poll_s: float = 0.01) -> bool:
    """True as soon as predicate() is true; False when timeout seconds pass first."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if predicate():
            return True
        time.sleep(poll_s)
    return False
