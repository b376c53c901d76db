"""Argument validation: one policy and one message format for the whole package.

Policy: a value of the wrong *type* raises :class:`TypeError`; a value of the
right type but outside what is allowed (range, shape, finiteness, choice)
raises :class:`ValueError`.  Both are raised before any work is done.  Every
message names the argument, what was expected and what was given::

    n_trials must be an integer >= 1, got 0
    n_trials must be an integer, got str 'ten'
    x1 must have shape (7,), got (6,)

Booleans are never accepted where a number is expected (``True`` is an
``int`` in Python, but never a trial count).
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Sequence
from typing import Any

import numpy as np

__all__ = [
    "array",
    "choice",
    "describe",
    "instance",
    "integer",
    "real",
    "vector",
]


def describe(value: Any) -> str:
    """How a given value is shown in a message: its type and, when short, its repr."""
    text = repr(value)
    if len(text) > 60:
        text = text[:57] + "..."
    if isinstance(value, (bool, np.bool_, numbers.Number, str, type(None))):
        kind = type(value).__name__
        return text if kind in ("int", "float") else f"{kind} {text}"
    if isinstance(value, np.ndarray):
        return f"array of shape {value.shape}"
    return f"{type(value).__name__} {text}"


def _range_text(low, high, low_open: bool, high_open: bool) -> str:
    parts = []
    if low is not None:
        parts.append(f"{'>' if low_open else '>='} {low:g}")
    if high is not None:
        parts.append(f"{'<' if high_open else '<='} {high:g}")
    return " and ".join(parts)


def integer(name: str, value: Any, *, low: int | None = None, high: int | None = None) -> int:
    """``value`` as an ``int`` in ``[low, high]`` (numpy integers accepted, bools refused)."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Integral):
        raise TypeError(f"{name} must be an integer, got {describe(value)}")
    v = int(value)
    if (low is not None and v < low) or (high is not None and v > high):
        bounds = _range_text(low, high, False, False)  # (the message only when it fails)
        raise ValueError(f"{name} must be an integer {bounds}, got {v}")
    return v


def real(
    name: str,
    value: Any,
    *,
    low: float | None = None,
    high: float | None = None,
    low_open: bool = False,
    high_open: bool = False,
) -> float:
    """``value`` as a finite ``float`` within the bounds (open bounds exclude the end)."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real):
        raise TypeError(f"{name} must be a real number, got {describe(value)}")
    v = float(value)
    if (math.isfinite(v) and (low is None or not (v < low or (low_open and v == low)))
            and (high is None or not (v > high or (high_open and v == high)))):
        return v
    bounds = _range_text(low, high, low_open, high_open)  # (the message only when it fails)
    expected = "a finite real number" + (f" {bounds}" if bounds else "")
    raise ValueError(f"{name} must be {expected}, got {v if not math.isfinite(v) else f'{v:g}'}")


def choice(name: str, value: Any, options: Sequence[Any]) -> Any:
    """``value`` if it is one of ``options``."""
    if value not in options:
        listed = ", ".join(repr(o) for o in options)
        raise ValueError(f"{name} must be one of {listed}, got {value!r}")
    return value


def instance(name: str, value: Any, cls: type | tuple[type, ...], what: str | None = None) -> Any:
    """``value`` if it is an instance of ``cls`` (``what`` names the expected type)."""
    if not isinstance(value, cls):
        if what is None:
            names = cls if isinstance(cls, tuple) else (cls,)
            what = " or ".join(c.__name__ for c in names)
        raise TypeError(f"{name} must be {what}, got {type(value).__name__}")
    return value


def array(
    name: str,
    value: Any,
    *,
    shape: tuple[int | None, ...] | None = None,
    ndim: int | None = None,
    finite: bool = True,
) -> np.ndarray:
    """``value`` as a new float array; ``shape`` entries ``None`` are free.

    Complex input is refused (a ``TypeError``) rather than silently truncated.
    """
    if isinstance(value, (str, bytes)):
        raise TypeError(f"{name} must be a real numeric array, got {describe(value)}")
    try:
        probe = np.asarray(value)
    except (TypeError, ValueError) as exc:
        raise TypeError(f"{name} must be a real numeric array: {exc}") from None
    if np.iscomplexobj(probe):
        raise TypeError(f"{name} must be real, got a complex array")
    if probe.dtype.kind not in "biuf" and probe.dtype != object:
        raise TypeError(f"{name} must be a real numeric array, got dtype {probe.dtype}")
    try:
        arr = np.array(probe, dtype=float)
    except (TypeError, ValueError) as exc:
        raise TypeError(f"{name} must be a real numeric array: {exc}") from None
    if ndim is not None and arr.ndim != ndim:
        raise ValueError(f"{name} must be {ndim}-D, got shape {arr.shape}")
    if shape is not None:
        ok = arr.ndim == len(shape) and all(
            s is None or s == a for s, a in zip(shape, arr.shape, strict=False)
        )
        if not ok:
            want = "(" + ", ".join("*" if s is None else str(s) for s in shape)
            want += ",)" if len(shape) == 1 else ")"
            raise ValueError(f"{name} must have shape {want}, got {arr.shape}")
    if finite and not np.all(np.isfinite(arr)):
        bad = tuple(int(i) for i in np.argwhere(~np.isfinite(arr))[0])
        raise ValueError(f"{name} must be finite; entry {bad} is {arr[bad]}")
    return arr


def vector(name: str, value: Any, length: int | None = None) -> np.ndarray:
    """``value`` as a finite 1-D float array, of ``length`` entries if given."""
    return array(name, value, shape=(length,))
