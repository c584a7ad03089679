"""Task functions for the task-graph tests, in a module the Dask workers and their task processes
import by name (tests/python is on their import path, as it is on the tests')."""

import os
import time

import numpy as np


def square(x: int, pause: float = 0.0) -> dict:
    """x squared, after `pause` seconds; with the process that computed it."""
    time.sleep(pause)
    return dict(x=x, square=x * x, pid=os.getpid())


def total(**parts) -> int:
    """The sum of the squares of its inputs (the results of square tasks)."""
    return sum(p["square"] for p in parts.values())


def fails(message: str) -> None:
    raise ValueError(message)


def array_of(n: int) -> np.ndarray:
    return np.arange(n, dtype=np.float32)


def finest(**inputs):
    """The largest x among its inputs that succeeded (those that failed come as None)."""
    return max(p["x"] for p in inputs.values() if p is not None)
