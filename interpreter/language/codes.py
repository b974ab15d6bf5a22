"""Every diagnostic code armscript emits, with what it means and what to do.

``docs/errors.md`` is generated from this table (``python -m armscript.interpreter.language.codes``) and a
test keeps the two, and the codes used in the code, in step.
"""

from __future__ import annotations

import sys

# code: (title, explanation)
CODES: dict[str, tuple[str, str]] = {
    # syntax
    "E0001": ("unexpected character", "A character that is not part of the language (`@`, a NUL byte, ...)."),
    "E0002": ("unexpected token", "A word or symbol where the grammar allows something else: the one to three words "
              "the statement needs are named, with how it is written; else the help lists what may come."),
    "E0003": ("string is not closed", "A `\"` without its closing `\"` on the same line."),
    "E0004": ("nesting is too deep", "More than 64 open brackets; split the expression with `let`."),
    "E0005": ("expression is too long", "More than 200 levels of operators in one expression."),
    "E0006": ("line is too long", "More than 100,000 characters of code on one line; split it."),
    "E0010": ("expected a point", "A position goes here: `(x, y)` or `(x, y, z)` in mm."),
    "E0011": ("expected the end of the statement", "Two statements on one line need a `;` between them; after a "
              "name, two values need an operator between them (`p + (0, 0, 20)`)."),
    "E0012": ("block is not closed", "A `{` without its `}`, or the file ends inside a block."),
    "E0013": ("expected a block", "`repeat`, `draw`, `settings` and `task` take their statements in `{ }`."),
    "E0014": ("unknown motion option", "Options are `pitch`, `elbow`, `in`, `at`, `profile`, `straight` and, on a "
              "line, `blend`; `grip`, `wait`, `pick pen` and `return pen` take none (a grip takes only `force`)."),
    "E0015": ("expected `->`", "`move cube A -> B` and `line P -> Q` join their ends with `->`."),
    "E0016": ("expected a unit or an operator", "After a number: a unit (mm, deg, s, mm/s, %, ...) or an operator."),
    "E0017": ("expected what to grip", "`grip open`, `grip close`, `grip 20 mm` or `grip 60 %`."),
    "E0018": ("point is not closed", "A point has 2 or 3 coordinates separated by `,` and closed by `)`."),
    "E0019": ("expected a name", "A name starts with a letter or `_`; keywords cannot be names, and a task cannot "
              "take a command's word (`home`, `up`, `wait`, ...: its call would read as the command)."),
    "E0020": ("expected a value", "A number with its unit, a point or a name goes here; the help says which, by "
              "the word before it. A key word or a statement's word where a value goes (`up grip`) is this too."),
    "E0021": ("expected `=`", "`let NAME = VALUE`."),
    "E0022": ("expected a parameter list", "`task NAME(a, b) { ... }`; write `()` for none."),
    "E0023": ("statement not understood", "No statement starts like this: a misspelt statement, two words run "
              "together (`flipcube`), a setting outside `settings { }`, a motion option on a line of its own, a "
              "task called without `( )`, a point alone, a `}` that closes no block, or a word another language "
              "starts a statement with (`sleep`, `for`, `def`, `open`: the help says this language's); see "
              "docs/language.md."),
    "E0024": ("expected `on paper`", "A drawing is `draw on paper { ... }`."),
    "E0025": ("expected what comes after `->`", "After `->`: the spot a cube goes to, or a line's next point or "
              "`close`."),
    "E0026": ("expected the setting's value", "Settings are `NAME VALUE` (`speed 40 mm/s`), not `NAME = VALUE`."),
    # names
    "E0101": ("name is not defined", "A name used before it is defined (or misspelt); the help suggests a close one."),
    "E0102": ("name is already defined", "Names are defined once: spots, lets, tasks and parameters share one space. "
              "The robot, `cube size`, the pen holder, the paper and the plate are declared once."),
    "E0103": ("wrong number of arguments", "A call gives a task more or fewer arguments than its parameters."),
    "E0104": ("tasks call each other in a cycle", "Recursion is refused: every call is unrolled before the arm moves."),
    "E0105": ("not a task", "Only tasks can be called with `name(...)`; a move another robot language calls "
              "(`movej(...)`, `MoveL(...)`) is told this language's."),
    "E0106": ("declaration inside a block", "The scene (`spot`, `cube size`, ...) and tasks are declared at the top level."),
    "E0108": ("not a stroke", "Inside `draw on paper { }` go `line`, `arc`, `let`, `repeat` and calls of tasks that "
              "draw (their lines and arcs are the drawing's strokes); anything else there, also inside such a task, "
              "and a `draw` inside a drawing, is this error."),
    "E0109": ("scene changed after the first command", "The scene declarations describe the initial state."),
    "E0110": ("cannot load the robot profile", "The `robot` line names no built-in profile and no readable file."),
    # values and units
    "E0201": ("wrong kind of unit", "A length where an angle belongs, a speed where a duration belongs, ..."),
    "E0202": ("expected a point", "A number where a point belongs, or a point of the wrong size."),
    "E0203": ("expected a number", "A point or a word where a number belongs."),
    "E0204": ("number is not finite", "A number too large to represent (1e999) or an overflow."),
    "E0205": ("absurd magnitude", "A value far beyond any desktop arm (over 10 m, over an hour, ...)."),
    "E0206": ("division by zero", ""),
    "E0207": ("value out of range", "A negative length, a percentage over 100, an opening wider than the gripper."),
    "E0208": ("bad setting or profile value", "A setting without a value, or a word that is not one of its choices."),
    "E0209": ("not a whole number", "Counts (`repeat N`, `place N cubes`) are 0, 1, 2, ..."),
    "E0210": ("unknown setting", "The help suggests the closest known setting; docs/language.md lists them all."),
    "E0211": ("flip not in quarter turns", "Cubes flip by multiples of 90°."),
    "E0212": ("option given twice", "Each motion option appears at most once per command."),
    "E0213": ("both a duration and a speed", "A motion takes `in T` or `at SPEED`, not both."),
    "E0214": ("degenerate stroke", "A line with one point, or all its points the same, or an arc from an angle to the same angle."),
    "E0215": ("blend where there is no corner", "`blend R` rounds the corners of a `line`, a straight move into the next straight move, or a joint move (or `home`) into the next joint move (or `home`); other motions stop where they end."),
    # world state
    "E0301": ("no cube at the spot", "Picking from an empty spot; the note says where its last cube went."),
    "E0302": ("the pen is not held", "Drawing or returning the pen without `pick pen` first."),
    "E0303": ("not a spot", "Cubes move between declared spots: `spot NAME at (x, y)`."),
    "E0304": ("the gripper is busy", "Picking the pen twice, or handling a cube or the plate while holding the pen."),
    "E0305": ("there is no plate", "`rotate_plate` needs `plate center ... radius ... knob height ...`."),
    "E0306": ("there is no pen holder", "`pick pen` needs `pen holder at (x, y, z)`."),
    "E0307": ("there is no paper", "`draw on paper` needs `paper at z ...`."),
    "E0308": ("the program expands too far", "Repeats and calls unroll to more than 200,000 steps."),
    "E0309": ("the program lasts too long", "Every control period of a motion is planned, checked and "
              "compiled before the arm moves; more than two hours of motion (waits do not count: each costs "
              "two samples), or a program longer than a week, is refused at the command that crosses the "
              "limit. Split it, or wait less. A single motion that long (a speed of next to nothing) is "
              "refused where it is timed: give it a higher speed or a shorter `in`."),
    "E0310": ("a move that goes nowhere", "A cube moved onto its own spot without a flip, a stack onto itself."),
    "E0311": ("opening the gripper drops the pen", "Use `return pen` to put it back."),
    "E0312": ("cubes the gripper cannot hold", "`cube size` leaves the open gripper less than 4 mm of room around "
              "a cube (its opening is in the robot profile), or is thinner than the fingers' tips (twice the finger "
              "capsules' reach round the tool point in the profile's `[collision]`: 8 mm on the OpenManipulator-X), "
              "which would reach below a cube held at its middle."),
    "E0313": ("the scene cannot exist", "Two spots whose cubes would overlap, a spot on the robot's base, or a "
              "spot under the plate or the paper; a pen holder on the base, on a spot or on the plate, or lower than the "
              "pen's tip sticks out (the profile's `pen_tip_mm`); a plate on the base; the paper (where the program draws, and 20 mm beyond) under the plate or the pen holder. Move it."),
    "E0314": ("not enough time for the command", "`in T` on a command of several motions (moving a cube, turning "
              "the plate, a line of several legs, an arc) is the whole command's time: its grips and holds keep their "
              "own, and every motion needs at least one control period."),
    "E0315": ("not on the plate", "`rotate_plate to face P` turns the plate until the object at P faces the "
              "robot: P must lie on the plate, within its radius of its centre."),
    # dry run
    "E0316": ("the cubes turned with the plate", "A cube moved from (or onto) a spot on the plate, off its centre, "
              "after the plate turned: the cubes went round with it and the spot is a place on the table. Turn "
              "the plate back first, or keep cubes at its centre."),
    "E0401": ("out of reach", "A target, or a sample along a motion, that no joint angles reach at the pitch and "
              "elbow asked; the label says by how much, the help which pitches would work there."),
    "E0402": ("no grasp sequence for a cube", "Picking, flipping or placing a cube needs grasp pitches reachable at "
              "each end; the note lists the pitches reachable at each spot."),
    "E0403": ("joint limit", "A sample outside a joint's limits (the profile's, within the servo's tick range)."),
    "E0404": ("the arm would hit the table", "The tool below z = 0 (or the held pen's tip, with the profile's "
              "`pen_tip_mm`), or the elbow or wrist below the profile's table clearance. A target in the table is told to be raised (a `down`, how far it can go); a path "
              "that dips below it between its ends, another way."),
    "E0405": ("too fast for a joint", "A joint would turn faster than the servo's no-load speed; the help gives a "
              "duration that fits."),
    "E0406": ("too sudden for a joint", "A joint would accelerate faster than the profile allows: more time or a "
              "smoother profile. A command both too fast and too sudden is one error, the one whose time is longer "
              "(it cures both), the other in a note; on a cube move, a flip or a plate turn the time is the whole "
              "command's. The help's `in T` is tried on the command (planned with it) before it is given; a "
              "`linear` motion whose cure in time would more than double it is told `profile quintic` on the command "
              "first, where that checks."),
    "E0407": ("jump between solutions", "A joint would turn more than 20° in one control period: the path crosses "
              "the base axis or a branch of the inverse kinematics, or goes round behind the robot, past the base's "
              "range."),
    # warnings
    "E0408": ("the arm would hit an object", "A part of the arm (a capsule of the profile's `[collision]`), "
              "or the cube it carries, comes closer than the collision margin to a cube stack, the pen holder, "
              "the plate or its knob, or the paper at some sample of a motion. What the gripper means to touch "
              "(the cube it moves and what that stands on, the holder while taking the pen, the knob while "
              "turning the plate, the paper under the pen while drawing) is exempt. The label says which part, how "
              "deep and where; the help what to change: the `pen lift` that clears the drawing, how far to move a "
              "neighbouring spot, or where to put what stands beside the robot's base or where the arm starts."),
    "E0409": ("the arm would hit itself", "Two parts of the arm that are not joined (the gripper and the base, "
              "say) come closer than the collision margin. The help names the pitch nearest the command's own (its "
              "`pitch`, or the `pen pitch`) with which it keeps clear, planned before it is told."),
    "W0001": ("unused name", "A `let` that nothing uses."),
    "W0002": ("unused spot", "A spot no command moves a cube to or from."),
    "W0003": ("unused task", "A task that is never called."),
    "W0004": ("setting has no effect", "A pen setting in a program that does not draw, `clearance` without cubes or "
              "a plate, `blend` without a line, `grip force` where nothing grips by it, `ramp` without trapezoid, ..."),
    "W0006": ("no robot declared", "The program assumes the OpenManipulator-X."),
    "W0008": ("the program ends holding the pen", "Add `return pen`."),
    "W0009": ("places no cube", "`place 0 cubes`."),
    "W0010": ("a turn by 0°", "A flip of a cube, or a turn of the plate, by 0°: it does nothing; a flip or a turn "
              "`by` whole turns (360°) moves the cube or the plate and leaves it as it was."),
    "W0011": ("cubes turn with the plate", "armscript tracks spots, not places on the plate; keep cubes at its centre."),
    "W0012": ("a long wait in bare seconds", "`wait 500` waits 500 s: a bare number is seconds. Write the unit "
              "(`wait 500 ms`, `wait 8 s`); the warning comes from 30 s up."),
    "W0013": ("a joint at its limit", "A joint comes within 1° of its limit (inside it): no room for the "
              "end-of-move correction or the arm's play."),
    "W0014": ("a blend with nothing to blend into", "A move's `blend R` needs a next move of its kind: a straight move "
              "with the same speed, pitch, elbow and no `in T` after a straight one, a joint move after a joint one. "
              "Otherwise the tool stops there, as without it."),
    "W0015": ("an option the command does not use", "The command sets this itself: a stroke inside `draw` "
              "takes its own `at`, `in`, `profile` and `blend`, but its pitch and elbow are the drawing's (the "
              "`pen pitch` and `elbow` settings); `home` is a pose of the joints (no `pitch`, `elbow` or "
              "`straight`); `move cube` chooses its grasps' pitch and elbow and its straight parts; `rotate_plate` "
              "its pitch, elbow, profile and straight drags, at a tool speed. The help says which."),
    "W0016": ("a blend at a joint speed", "A line's `blend R` is timed by a tool speed; a line `at` a joint speed "
              "(deg/s) stops at each corner. Give its speed in mm/s to blend it."),
    "W0017": ("a repeat that runs nothing", "`repeat 0 { ... }`: its body is checked for mistakes of names and "
              "units, and never runs."),
    "W0018": ("a drawing that draws nothing", "A `draw on paper { }` with no line or arc (also none from the tasks "
              "and repeats in it): the arm does nothing for it."),
    "W0019": ("a move that goes nowhere", "`move by (0, 0, 0)`, `up 0 mm`, `down 0 mm`: the arm stays where it is; "
              "`wait T` waits."),
}


def markdown() -> str:
    out = ["# Error codes", "",
           "Every diagnostic has a code: `E` for errors (the program does not run), `W` for warnings.",
           "`arm check --format json` gives the same codes to editors (`arm lsp` shows them as you type).",
           "The full rendering shows the source line with a caret under the spot, a label, and `help:`",
           "with what to do. Where the fix is sure (a misspelled name, unit, setting, profile or",
           "statement word), the JSON's `replacement` is the text the span should be, and the editor",
           "offers it as a quick fix. That, and the change a dry run's help names, is each diagnostic's",
           "`fix` in the JSON, which `arm check --fix` makes in the file (docs/editors.md).", ""]
    sections = [("E00", "Syntax"), ("E01", "Names"), ("E02", "Values and units"), ("E03", "World state"),
                ("E04", "Dry run: kinematics and limits"), ("W", "Warnings")]
    for prefix, title in sections:
        rows = [(c, t, e) for c, (t, e) in CODES.items() if c.startswith(prefix)]
        if not rows:
            continue
        out += [f"## {title}", "", "| code | meaning | details |", "|---|---|---|"]
        out += [f"| {c} | {t} | {e} |" for c, t, e in rows]
        out.append("")
    return "\n".join(out)


if __name__ == "__main__":  # pragma: no cover
    sys.stdout.write(markdown())
