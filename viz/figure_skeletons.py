"""A figure's empty panels, made ahead of its data while a run is still going on.

Making a figure's panels (the figure, its grid of axes and their shared axes) and the tick
objects matplotlib makes at the first draw (a few dozen a figure, each with its lines
and texts) is about a third of the time it takes to draw one of the package's figures,
and none of it depends on the run's numbers.  The process that draws a run's figures
(:mod:`scara_pin.app.figure_processes`) waits, while the run gets ready, on a processor
that is otherwise idle: it makes the panels of the figures it expects then
(:func:`prepare`), and a figure function takes them (:func:`take`) instead of making its
own.  Prepared or not, the panels are made by the same function of the figure's module
(registered with :func:`builder`), so that the PNG files are the same bytes either way;
a prepared skeleton that no figure takes is simply never used.
"""

from __future__ import annotations

import threading
from collections.abc import Callable, Hashable, Iterable
from typing import TYPE_CHECKING, Any, TypeVar

if TYPE_CHECKING:
    from matplotlib.axis import Axis

__all__ = ["TICKS", "builder", "forget", "kinds", "prepare", "prepared", "take"]

#: Major ticks made ahead on each axis of a prepared skeleton.  A draw makes one tick a
#: location the locator gives (5-9 on the package's panels) and uses the first ones of
#: those made ahead; an axis that needs more makes them then.
TICKS = 9

_F = TypeVar("_F", bound=Callable[..., Any])

_BUILDERS: dict[str, Callable[..., tuple[Any, ...]]] = {}
_MINOR: dict[str, Callable[[tuple[Any, ...]], Iterable[tuple[Axis, int]]]] = {}
_KEPT: dict[tuple[Hashable, ...], list[tuple[Any, ...]]] = {}
_LOCK = threading.Lock()


def builder(kind: str, minor: Callable[[tuple[Any, ...]], Iterable[tuple[Axis, int]]]
            | None = None) -> Callable[[_F], _F]:
    """Register the function that makes the skeletons of a figure kind.

    Parameters
    ----------
    kind : str
        The kind's name (``"joint"``, ``"force"``); unique.
    minor : callable, optional
        ``minor(skeleton)``: the axes of a skeleton that will likely have many minor
        ticks (a logarithmic axis over a few decades: eight a decade), each with how
        many to make ahead.  Default: one on every axis (as matplotlib makes).

    Returns
    -------
    callable
        A decorator: the function, registered.  It takes hashable arguments (those of
        :func:`prepare` and :func:`take`) and returns a tuple whose first element is the
        :class:`~matplotlib.figure.Figure`.
    """
    def register(make: _F) -> _F:
        if kind in _BUILDERS:
            raise ValueError(f"figure skeleton kind {kind!r} is already registered")
        _BUILDERS[kind] = make
        if minor is not None:
            _MINOR[kind] = minor
        return make

    return register


def kinds() -> list[str]:
    """The registered figure kinds, in the order they were registered.

    Returns
    -------
    list of str
    """
    return list(_BUILDERS)


def _builder(kind: str) -> Callable[..., tuple[Any, ...]]:
    try:
        return _BUILDERS[kind]
    except KeyError:
        raise ValueError(f"unknown figure skeleton kind {kind!r}; expected one of "
                         f"{sorted(_BUILDERS)}") from None


def take(kind: str, *args: Hashable) -> tuple[Any, ...]:
    """The skeleton of a figure: one made ahead by :func:`prepare`, else a new one.

    Parameters
    ----------
    kind : str
        A registered kind.
    *args
        The builder's arguments.

    Returns
    -------
    tuple
        What the kind's builder returns (the figure first); taken, it is the caller's.

    Raises
    ------
    ValueError
        If ``kind`` is not registered.
    """
    make = _builder(kind)
    with _LOCK:
        kept = _KEPT.get((kind, *args))
        if kept:
            return kept.pop(0)
    return make(*args)


def prepare(kind: str, *args: Hashable) -> None:
    """Make one skeleton now, with its ticks, for a later :func:`take` of the same key.

    Parameters
    ----------
    kind : str
        A registered kind.
    *args
        The builder's arguments.

    Raises
    ------
    ValueError
        If ``kind`` is not registered.
    """
    made = _builder(kind)(*args)
    for ax in made[0].axes:
        for axis in (ax.xaxis, ax.yaxis):
            axis.get_major_ticks(TICKS)
            axis.get_minor_ticks(1)
    for axis, count in _MINOR.get(kind, lambda made: ())(made):
        axis.get_minor_ticks(count)
    with _LOCK:
        _KEPT.setdefault((kind, *args), []).append(made)


def prepared(kind: str, *args: Hashable) -> int:
    """How many skeletons of this key are waiting to be taken.

    Parameters
    ----------
    kind : str
    *args

    Returns
    -------
    int
    """
    with _LOCK:
        return len(_KEPT.get((kind, *args), ()))


def forget() -> None:
    """Drop every skeleton made ahead and not taken."""
    with _LOCK:
        _KEPT.clear()
