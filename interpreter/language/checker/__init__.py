"""``check(program) -> CheckResult``: the front-end check of a parsed program.

It resolves names (defined before use, never redefined), evaluates every expression with its
units and dimensions, expands tasks and repeats (refusing recursion and explosive expansion),
applies the settings and tracks the world (cubes on spots, the pen) to catch what needs no
kinematics: picking from an empty spot, drawing without the pen, a spot that does not exist.
The result is a flat list of ops (``ops.py``) for the planner; nothing here solves kinematics.

The work is split over one shared core (``core.Checker``: names, values, settings, the driver)
and one module per family of statements: ``scene`` (declarations and settings), ``motions``,
``cubes``, ``pen`` (the pen, strokes and the plate) and ``tasks`` (tasks, calls, repeats).
``HANDLERS`` maps each statement type to the function that checks it.
"""

from __future__ import annotations

from .. import ast
from ..diagnostics import Diagnostic
from . import cubes, motions, pen, scene, tasks
from .core import CheckedProgram, Checker, CheckResult, CheckTrace, Expansion, calls_in
from .settings import SETTINGS


def _nothing(ck: Checker, s) -> None:
    """``robot`` lines and task bodies are handled by the driver (a body runs when called)."""


HANDLERS = {
    ast.RobotDecl: _nothing,
    ast.TaskDef: _nothing,
    ast.CubeDecl: scene.cube_decl,
    ast.SpotDecl: scene.spot_decl,
    ast.PlaceDecl: scene.place_decl,
    ast.PenHolderDecl: scene.pen_holder_decl,
    ast.PaperDecl: scene.paper_decl,
    ast.PlateDecl: scene.plate_decl,
    ast.Settings: scene.settings,
    ast.Let: scene.let,
    ast.MoveTo: motions.move_to,
    ast.MoveBy: motions.move_by,
    ast.Up: motions.up,
    ast.Down: motions.down,
    ast.Home: motions.home,
    ast.Grip: motions.grip,
    ast.Wait: motions.wait,
    ast.MoveCube: cubes.move_cube,
    ast.FlipCube: cubes.flip_cube,
    ast.Stack: cubes.stack,
    ast.PickPen: pen.pick_pen,
    ast.ReturnPen: pen.return_pen,
    ast.Draw: pen.draw,
    ast.Line: pen.line,
    ast.Arc: pen.arc,
    ast.RotatePlate: pen.rotate_plate,
    ast.Repeat: tasks.repeat,
    ast.Call: tasks.call,
}


def check(program: ast.Program, robot_override=None, trace: CheckTrace | None = None) -> CheckResult:
    """Check a parsed program. ``robot_override`` (a Robot) replaces the program's ``robot`` line;
    ``trace`` (a ``CheckTrace``) is filled with what an editor asks about: values, uses, the world."""
    ck = Checker(program, robot_override, HANDLERS, trace)
    _run(ck)
    if trace is not None:
        trace.spots, trace.robot, trace.paper_z_mm = dict(ck.spots), ck.robot, ck.paper_z
    diags = _dedupe(ck.diagnostics)
    ok = not any(d.is_error for d in diags)
    result = None
    if ok:
        result = CheckedProgram(ck.robot, ck.scene(), ck.ops, program.source,
                                {k: len(v) for k, v in ck.stacks.items()})
    return CheckResult(result, diags)


def _run(ck: Checker) -> None:
    """The robot line and the tasks first, then every statement in order, then the final warnings."""
    stmts = ck.program.statements
    for s in stmts:
        if isinstance(s, ast.RobotDecl):
            if ck.robot_decl is not None:
                ck.err("E0102", "the robot is declared twice", s.span, "second `robot` line",
                       related=((ck.robot_decl.span, "first declared here"),),
                       help="keep one `robot` line")
                continue
            ck.robot_decl = s
        elif isinstance(s, ast.TaskDef):
            tasks.declare_task(ck, s)
    ck.load_robot()
    tasks.find_recursion(ck)
    for c in calls_in(stmts):  # a task named in any call counts as used
        if c.name.text in ck.task_bindings:
            ck.task_bindings[c.name.text].used = True
    try:
        for s in stmts:
            ck.statement(s, top_level=True)
        tasks.probe_uncalled_tasks(ck)
    except Expansion:
        return
    ck.final_warnings()


def _dedupe(diags: list[Diagnostic]) -> list[Diagnostic]:
    seen, out = set(), []
    for d in diags:
        key = (d.code, d.span.start if d.span else None, d.message, d.label)
        if key not in seen:
            seen.add(key)
            out.append(d)
    return out


__all__ = ["HANDLERS", "SETTINGS", "CheckResult", "CheckTrace", "CheckedProgram", "check"]
