"""A statement that runs more than once: in a task called with other arguments, or in a repeat.

It is written once, so a pitch written on it is every run's. A help that names one (E0401's) must
reach what every run reaches, or following it for one run puts another out of reach: the later
runs of `repeat 3 { up 38 mm }` go higher than the first, and a task's `move to p` goes where
each call's argument says. ``run_points`` gives those points; the planner's help names the pitch
that reaches them all, where there is one (``PlanContext.calls_help``). Points are mm.
"""

from __future__ import annotations

import numpy as np

from ...language import ops as O
from ...language.source import span_key

#: the ops that leave the tool where it was (a grip, a wait): the runs' points are followed through them
_STILL = (O.GripOp, O.WaitOp)


def runs_words(op) -> str:
    """How a help names the runs of ``op``'s statement: "calls of its task", "runs of its repeat",
    or, for a repeat in a task, "runs of it"."""
    if not op.repeats:
        return "calls of its task"
    return "runs of its repeat" if not op.call_stack else "runs of it"


def span_index(ops) -> dict:
    """``span_key`` of each statement -> the indices of its ops in ``ops`` (every call and run of it)."""
    out: dict = {}
    for i, o in enumerate(ops):
        out.setdefault(span_key(o.span), []).append(i)
    return out


def run_points(ops, i: int, index: dict, starts: dict | None = None) -> tuple[np.ndarray, int] | None:
    """The points (K, 3) mm that the runs of op ``i``'s statement reach at its one pitch, and how many
    runs reach different ones; None when there is one run, or every run reaches the same.

    - a `move to`, a line or an arc in the air: each run's target or points along its stroke;
    - a relative move (`move by`, `up`, `down`): each run's target as every move before it reaches
      its own (a `move to` its target, a relative move its delta on, a line its last point), followed
      from each run planned so far, ``starts`` (op index -> the tool there, mm), as far as the
      program's ops say where the tool is (a cube move, the pen, the plate or `home` end that). So
      every run's help names the same pitch, however the runs before it failed.
    ``index``: ``span_index(ops)``."""
    op = ops[i]
    if isinstance(op, O.MoveByOp):
        if not starts:  # no run of it planned from a known place: nothing to follow
            return None
        found: dict = {}
        for k in sorted(starts):
            if k not in found:
                for run, target in _relative_targets(ops, k, starts[k], index):
                    found.setdefault(run, target)
        each = [p[None, :] for p in found.values()]
    elif isinstance(op, (O.MoveToOp, O.LineOp, O.ArcOp)) and not getattr(op, "on_paper", False):
        from .pen import stroke_points

        mine = [ops[k] for k in index.get(span_key(op.span), ()) if type(ops[k]) is type(op)]
        each = [np.atleast_2d(np.asarray(o.target_mm, dtype=float)) if isinstance(o, O.MoveToOp) else stroke_points(o)
                for o in mine]
    else:
        return None
    distinct = len({e.round(3).tobytes() for e in each})
    return (np.vstack(each), distinct) if distinct > 1 else None


def _relative_targets(ops, i: int, here_mm, index: dict) -> list[tuple[int, np.ndarray]]:
    """(op index, target mm) of op ``i`` (a relative move from ``here_mm``) and of its statement's
    later runs, the tool followed from op to op as each reaches its own target, while the ops say
    where it is."""
    later = set(index.get(span_key(ops[i].span), ()))
    at = np.asarray(here_mm, dtype=float)
    out = []
    for k in range(i, len(ops)):
        o = ops[k]
        if isinstance(o, O.MoveByOp):
            at = at + np.asarray(o.delta_mm, dtype=float)
        elif isinstance(o, O.MoveToOp):
            at = np.asarray(o.target_mm, dtype=float)
        elif isinstance(o, O.LineOp) and not o.on_paper:
            at = np.asarray(o.points_mm[0 if o.closed else -1], dtype=float)
        elif not isinstance(o, _STILL):
            break
        if k in later:
            out.append((k, at.copy()))
    return out
