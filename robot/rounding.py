"""Tick-aware rounding: which whole ticks put the tool nearest its path.

A servo takes whole ticks (0.088° each on an XM430), so every planned joint angle is rounded.
Rounding each joint to its nearest tick is not the best choice for the tool: the four errors add
up through the arm (0.4–0.5 mm at the tool on the shipped lines). This module chooses, per sample,
among the 16 floor/ceil combinations of the four joints, the one whose tool point is nearest the
sample's planned (Cartesian) target:

    score = |tool - target| mm + PITCH_WEIGHT_MM_PER_RAD · |pitch - planned pitch| rad

(the pitch weighs as the tool-point shift it would cause 10 mm beyond the tool: a tie-break).
The tool point of each combination is exact to first order: the closed-form Jacobian
(``kinematics.tool_jacobian``) times the combination's offset from the exact angles; the
second-order term is under 0.002 mm for a tick. Samples without a Cartesian target (joint-space
moves, holds) score by their distance from the exact ticks, so they take the nearest.

**No chatter.** A joint must never step against its own motion: between two samples whose exact
tick value rises (falls, stays) the rounded tick rises or stays (falls or stays, stays). Within
one integer tick a joint's choice is then a switch from floor to ceiling (rising) or back, and
across ticks the rule holds by itself. ``_no_chatter`` keeps each sample's best combination where
that keeps the rule and solves the runs that break it again, joint by joint, each exactly as a
two-state chain (``_chain_best``: switch points from cumulative sums; ``_scan_best``, where a joint
turns inside a tick: the run cut into one-way pieces, chained by min-plus scans). Everything is
vectorized over the samples.
"""

from __future__ import annotations

import numpy as np

from . import backlash, servo_map
from . import kinematics as kin

PITCH_WEIGHT_MM_PER_RAD = 10.0
STILL_TICKS = 1e-6  # a joint that moves less than this between samples is still (IK's last digits)
COMBOS = ((np.arange(16)[:, None] >> np.arange(4)[None, :]) & 1).astype(np.int64)  # (16, 4): bit j ceil joint j
COMBOS_F = COMBOS.astype(float)
SCORE_CHUNK = 4096  # rows scored at a time
SWEEPS = 2  # rounds over the four joints (each settles every joint; the second improves on the first)


def path_ticks(robot, q_rad, target_mm=None, pitch_rad=None, t_s=None) -> np.ndarray:
    """The motors' ticks (N, 4) int64 for link angles ``q_rad`` (N, 4), each within one tick of the
    exact value and inside the profile's tick limits; rows with a finite ``target_mm`` (N, 3) (and
    ``pitch_rad`` (N,)) are rounded for the tool's sake, the rest to the nearest tick. With the
    profile's backlash, the exact value leads the link by half the play in its direction of
    motion (``backlash.offsets_ticks``, over the samples' times ``t_s`` (N,) s), and the tool is
    scored where the links put it."""
    prof = robot.profile
    gain, zero = servo_map.tick_gain_and_zero(prof)
    q = np.asarray(q_rad, dtype=float).reshape(-1, 4)
    finite = np.all(np.isfinite(q), axis=1)
    exact = q * gain
    exact += zero
    if not finite.all():
        exact[~finite] = 0.0
    play = backlash.offsets_ticks(robot, q, t_s) if any(prof.servo.backlash_rad) else None
    if play is not None:
        exact += play
    # a value within STILL_TICKS of a whole tick is that tick: IK's last digits must not carry a
    # still joint across a tick boundary, where the rule against chatter does not link samples
    whole = np.rint(exact)
    near = np.abs(exact - whole) < STILL_TICKS
    np.copyto(exact, whole, where=near)
    floor = np.floor(exact, out=whole)
    lo, hi = robot.joint_tick_limits
    # a sample the same as the one before (a hold) takes the same ticks: solve the distinct ones
    same = np.zeros(len(q), dtype=bool)
    same[1:] = np.all(exact[1:] == exact[:-1], axis=1)
    held = same.any()
    if held:
        keep = np.flatnonzero(~same)
        ex, fl, ok = exact[keep], floor[keep], finite[keep]
    else:
        ex, fl, ok = exact, floor, finite
    link = ex if play is None else ex - (play[keep] if held else play)  # where the links are: scored
    frac = ex - fl
    # the cost of each combination: its score to the fourth power (the worst samples weigh most);
    # the score is the ticks from the exact values (nearest first), and for the rows with a
    # target, the tool's distance from it (mm) instead
    cartesian = np.zeros(len(ex), dtype=bool)
    if target_mm is not None and len(q):
        target = np.asarray(target_mm, dtype=float).reshape(-1, 3)
        pitch = None if pitch_rad is None else np.asarray(pitch_rad, dtype=float)
        if held:
            target, pitch = target[keep], None if pitch is None else pitch[keep]
        cartesian = np.all(np.isfinite(target), axis=1) & ok
    cost = np.empty((len(ex), 16))
    other = np.flatnonzero(~cartesian)
    if other.size:
        f = frac[other]
        cost[other] = _fourth(f.sum(axis=1)[:, None] + (1.0 - 2.0 * f) @ COMBOS_F.T)  # score: sum of |bit - frac|
    rows = np.flatnonzero(cartesian)
    for a in range(0, rows.size, SCORE_CHUNK):  # in cache-sized pieces: the (rows, 16) temporaries stay small
        r = rows[a:a + SCORE_CHUNK]
        cost[r] = _fourth(_tool_score(robot, ex[r], fl[r], target[r], None if pitch is None else pitch[r],
                                      gain, zero, link[r]))
    # a ceiling above the tick limit (or equal to the floor: an exact tick), a floor below it: never
    no_ceiling = (fl + 1 > hi) | (frac == 0.0)
    no_floor = fl < lo
    flagged = np.flatnonzero((no_ceiling | no_floor).any(axis=1))
    if flagged.size:
        banned = no_ceiling[flagged].astype(float) @ COMBOS_F.T + no_floor[flagged].astype(float) @ (1.0 - COMBOS_F).T
        cost[flagged] = np.where(banned > 0, np.inf, cost[flagged])
    choice = _no_chatter(ex, fl, cost)
    if held:
        choice = choice[np.cumsum(~same) - 1]
    ticks = floor + COMBOS[choice]
    if not finite.all():
        ticks[~finite] = 0.0
    return np.clip(ticks, lo, hi, out=ticks).astype(np.int64)


def _fourth(score):
    """A score's fourth power, in place."""
    score *= score
    score *= score
    return score


def _tool_score(robot, exact, floor, target, pitch, gain, zero, link) -> np.ndarray:
    """(M, 16): each combination's tool distance from ``target`` (M, 3) mm, plus the pitch term;
    ``exact`` the motors' exact ticks, ``link`` the links' (the tool is where they put it)."""
    per_tick = 1.0 / gain  # rad per tick, signed by the direction
    pos, pitch0, jac, dpitch = kin.tool_jacobian(robot.geometry, (link - zero) * per_tick)
    jac *= per_tick[None, :, None]  # (M, 4, 3) mm per tick
    frac = exact - floor
    # each combination's miss is the all-floor miss plus its bits times the Jacobian: per axis, one
    # product (M, 4) x (4, 16), squared and summed
    base = pos - target - np.einsum("mj,mjk->mk", frac, jac)  # (M, 3)
    square = None
    for k in range(3):
        miss = jac[:, :, k] @ COMBOS_F.T
        miss += base[:, k, None]
        miss *= miss
        square = miss if square is None else square + miss
    score = np.sqrt(square, out=square)
    if pitch is not None:
        dp = dpitch * per_tick  # (4,) rad per tick
        score += PITCH_WEIGHT_MM_PER_RAD * np.abs((pitch0 - frac @ dp - np.nan_to_num(pitch))[:, None] + COMBOS_F @ dp)
    return score


def _agrees(t_from, t_to, motion) -> np.ndarray:
    """Whether ticks step from ``t_from`` to ``t_to`` with the exact motion's sign (-1, 0, 1)."""
    return (((motion > 0) & (t_to >= t_from)) | ((motion < 0) & (t_to <= t_from))
            | ((motion == 0) & (t_to == t_from)))


def _no_chatter(exact, floor, cost) -> np.ndarray:
    """(N,) the combination per sample that keeps the rule, for combination costs ``cost`` (N, 16)
    (a combination's bit j: joint j on its ceiling). Each sample starts from its best
    combination; then, joint by joint, only the runs (in one tick) where the joint would step
    against its motion are solved again: with the joints settled before it fixed and the others
    free, a sample's cost with j on its floor and on its ceiling is the least cost of the
    combinations that allow, and the floor/ceiling sequence of least total cost that keeps the
    rule is found exactly (``_chain_best``); the free joints then take their best given it. A
    second sweep solves once more, with every other joint as settled, the runs where another
    joint's bit changed since this one's was chosen: elsewhere it is at its best already (each
    sample at its own best given the others, keeping the rule; or a chain solved with the later
    joints free, whose costs for the chosen bits are unchanged and for the others no lower).
    Runs already keeping the rule keep their best."""
    n = len(exact)
    code = np.argmin(cost, axis=1)  # each sample's combination, as its bits
    if n < 2:
        return code
    flat = cost.ravel()
    row16 = np.arange(n) * 16  # where each sample's costs start in ``flat``
    d = np.zeros((n, 4), dtype=np.int8)  # d[k]: the motion from sample k-1 to k (-1, 0, 1)
    de = np.diff(exact, axis=0)
    np.subtract(de > STILL_TICKS, de < -STILL_TICKS, out=d[1:], dtype=np.int8)
    same_cell = np.zeros((n, 4), dtype=bool)
    np.equal(floor[1:], floor[:-1], out=same_cell[1:])
    nearest = (exact - floor > 0.5).astype(np.int8)  # the bit of the nearest tick
    # stale bit j of a sample: another joint's bit there changed since joint j's was last chosen
    # at its best (a run where no sample is stale for j is already at its best for j: see below)
    stale = np.zeros(n, dtype=np.int64)
    runs = np.cumsum(~same_cell, axis=0, dtype=np.int32)  # per joint, its runs in one tick
    for sweep in range(SWEEPS):
        for j in range(4):
            # only the runs that need it: where the bits step against the motion (the first
            # sweep), or where another joint changed since (the second, to do better there)
            if sweep == 0:
                b = (code >> j) & 1
                wrong = same_cell[1:, j] & ~_agrees(b[:-1], b[1:], d[1:, j])
                need = runs[1:, j][wrong]
            else:
                need = runs[:, j][(stale >> j) & 1 == 1]
            if need.size == 0:
                continue
            redo = np.zeros(int(runs[-1, j]) + 1, dtype=bool)  # run ids grow along the samples
            redo[need] = True
            k = np.flatnonzero(redo[runs[:, j]])
            at = row16[k]
            bit = 1 << j
            per_bit = np.empty((len(k), 2))
            if sweep == 0:  # the joints after j are still free: the best of their combinations counts
                lower = code[k] & (bit - 1)
                free = np.arange(1 << (3 - j)) << (j + 1)  # the combinations of the joints after j
                for b in (0, 1):
                    per_bit[:, b] = flat[(at + (lower | (b * bit)))[:, None] + free].min(axis=1)
            else:  # the others as settled
                rest = at + (code[k] & ~bit)
                per_bit[:, 0] = flat[rest]
                per_bit[:, 1] = flat[rest + bit]
            link = same_cell[k, j].copy()
            link[1:] &= k[1:] == k[:-1] + 1  # a link only to the sample just before
            link[0] = False
            settled = _chain_best(per_bit, d[k, j], link, nearest[k, j]) * bit
            before = code[k]
            if sweep == 0 and j < 3:  # the free joints follow: the best given those settled
                lower = (before & (bit - 1)) | settled
                after = lower | free[np.argmin(flat[(at + lower)[:, None] + free], axis=1)]
                chosen_now = 16 - bit  # j and the joints after it: at their best given the rest
            else:
                after = (before & ~bit) | settled
                chosen_now = bit
            code[k] = after
            moved = after != before
            stale[k] &= ~chosen_now
            stale[k[moved]] |= 15 & ~chosen_now
    return code


def _sums(values):
    """Cumulative sums (K + 1,) from 0, exact enough to compare runs: the ``BIG`` costs are counted
    apart (integers) and the small ones summed apart, so a thousand BIGs never swamp a difference
    of a millionth between two small sums."""
    big = values >= BIG
    if not big.any():
        return np.concatenate([[0.0], np.cumsum(values)])
    count = np.concatenate([[0], np.cumsum(big)])
    small = np.concatenate([[0.0], np.cumsum(np.where(big, 0.0, values))])
    return _Sum(count, small)


class _Sum:
    """Cumulative sums as (count of BIG, sum of the rest); differences are BIG x count + rest."""

    def __init__(self, count, small):
        self.count, self.small = count, small

    def __getitem__(self, i):
        return _Sum(self.count[i], self.small[i])

    def __sub__(self, other):
        return (self.count - other.count) * BIG + (self.small - other.small)


BIG = 1e6  # the cost of a combination outside the tick limits (finite; far above any real cost, <= 1)


def _chain_best(cost, motion, link, nearest):
    """The bits (K,) in {0, 1} of least total ``cost`` (K, 2) such that across a ``link`` (K,)
    (sample k is bound to k - 1: the same tick) the bit never moves against ``motion`` (K,): rising
    only 0 -> 1, falling only 1 -> 0, still no change. The bound samples form runs; a run whose
    links go one way (or rest) is a step function with one switch, found from cumulative sums;
    a run that turns within the tick is solved by ``_scan_best`` (rare; on a tie between two best
    choices, costs nudged by a billionth break it, and failing that the run takes ``nearest``)."""
    k_n = len(cost)
    c = np.minimum(cost, BIG)
    new = ~link
    starts = np.flatnonzero(new)
    run = np.cumsum(new) - 1
    ends = np.append(starts[1:], k_n)  # one past each run's last sample
    up = link & (motion > 0)
    down = link & (motion < 0)
    has_up = np.logical_or.reduceat(up, starts)
    has_down = np.logical_or.reduceat(down, starts)
    # a run that falls is one that rises with the bits swapped
    falling = (has_down & ~has_up)[run]
    lo = np.where(falling, c[:, 1], c[:, 0])  # the cost before the switch
    hi = np.where(falling, c[:, 0], c[:, 1])  # ... and from it on
    c_lo, c_hi = _sums(lo), _sums(hi)
    idx = np.arange(k_n)
    may_switch = new | np.where(falling, down, up)  # before the run, or at a link that goes its way
    value = (c_lo[:-1] - c_lo[starts[run]]) + (c_hi[ends[run]] - c_hi[:-1])
    value[~may_switch] = np.inf
    never = c_lo[ends] - c_lo[starts]  # no switch: the "before" bit all along
    best_at = np.minimum.reduceat(value, starts)
    first = np.minimum.reduceat(np.where(value == best_at[run], idx, k_n), starts)
    switch = np.where(never <= best_at, ends, first)  # the first sample with the "after" bit
    bits = ((idx >= switch[run]) != falling).astype(np.int64)
    # a run at rest keeps one bit: the cheaper all along (a tie: the floor)
    still = ~has_up & ~has_down
    if still.any():
        ceiling = (c_hi[ends] - c_hi[starts]) < never  # in a run at rest, "before" is the floor
        rows = still[run]
        bits[rows] = ceiling[run][rows]
    turning = has_up & has_down
    if turning.any():
        rows = np.flatnonzero(turning[run])
        scanned = _scan_best(c[rows], motion[rows], link[rows])
        if scanned is None:
            nudge = 1e-9 * (1.0 + np.arange(rows.size) % 7)[:, None] * np.array([1.0, 2.0])
            scanned = _scan_best(c[rows] * (1.0 + nudge), motion[rows], link[rows])
        bits[rows] = nearest[rows] if scanned is None else scanned
    return bits


def _minplus(a, b):
    """Min-plus products of stacks of 2 x 2 matrices (..., 2, 2)."""
    return np.minimum(a[..., :, 0, None] + b[..., None, 0, :], a[..., :, 1, None] + b[..., None, 1, :])


def _scan_best(cost, motion, link):
    """``_chain_best`` for any runs, exactly. Each run is cut into pieces whose links all go one way
    (rising, falling or still; a run's first sample is a piece of its own); a piece's least cost
    from the bit before it to its own last bit is a 2 x 2 matrix read off cumulative sums (a rising
    or falling piece switches at most once), and each run's pieces are chained by min-plus scans
    from both ends (log of the most pieces in a run in steps). None where two choices tie (the
    caller then keeps the rule another way)."""
    n = len(cost)
    inf = np.inf
    new = ~link
    new[0] = True
    kind = np.where(new, 0, np.sign(motion).astype(np.int64) + 2)  # 0 a run's start, 1 falling, 2 still, 3 rising
    opens = new.copy()
    opens[1:] |= kind[1:] != kind[:-1]
    starts = np.flatnonzero(opens)
    ends = np.append(starts[1:], n)  # one past each piece's last sample
    m = len(starts)
    piece = np.cumsum(opens) - 1
    c = np.asarray(cost, dtype=float)
    s0, s1 = _sums(c[:, 0]), _sums(c[:, 1])
    total0, total1 = s0[ends] - s0[starts], s1[ends] - s1[starts]
    pkind = kind[starts]
    # a rising piece entered on 0 switches to 1 at its first sample s with 1 (falling: 1 -> 0)
    idx = np.arange(n)
    rising = pkind[piece] == 3
    before = np.where(rising, s0[idx] - s0[starts[piece]], s1[idx] - s1[starts[piece]])
    after = np.where(rising, s1[ends[piece]] - s1[idx], s0[ends[piece]] - s0[idx])
    value = before + after  # the piece's cost switching at this sample
    switch_cost = np.minimum.reduceat(value, starts)
    switch_at = np.minimum.reduceat(np.where(value == switch_cost[piece], idx, n), starts)
    step = np.full((m, 2, 2), inf)  # step[p, a, b]: from bit a before piece p to bit b at its end
    step[:, 0, 0] = total0
    step[:, 1, 1] = total1
    step[pkind == 3, 0, 1] = switch_cost[pkind == 3]
    step[pkind == 1, 1, 0] = switch_cost[pkind == 1]
    first = pkind == 0  # a run's first sample: its own cost, whatever came before
    step[first] = np.stack([c[starts[first]]] * 2, axis=1)
    run = np.cumsum(first) - 1
    head = np.flatnonzero(first)[run]
    tail = (np.append(np.flatnonzero(first)[1:], m) - 1)[run]
    longest = int((tail - head).max()) + 1
    at = np.arange(m)
    prefix = step.copy()  # prefix[p][a, b]: the best from the run's start to bit b at piece p's end
    offset = 1
    while offset < longest:
        k = at[at - offset >= head]
        prefix[k] = _minplus(prefix[k - offset], prefix[k])
        offset *= 2
    suffix = np.full_like(step, inf)  # suffix[p][a, b]: the best after piece p ending on a, to the run's end
    suffix[:, 0, 0] = suffix[:, 1, 1] = 0.0
    inner = at < tail
    suffix[inner] = step[at[inner] + 1]
    offset = 1
    while offset < longest:
        k = at[at + offset <= tail]
        suffix[k] = _minplus(suffix[k], suffix[k + offset])
        offset *= 2
    total = prefix.min(axis=1) + suffix.min(axis=2)  # (m, 2): the best with each bit at the piece's end
    best = total.min(axis=1)
    if not np.isfinite(best).all() or (np.abs(total[:, 0] - total[:, 1]) <= 1e-9 * np.maximum(best, 1e-300)).any():
        return None
    last = np.argmin(total, axis=1)  # each piece's last bit
    entry = np.empty(m, dtype=np.int64)  # the bit before each piece
    entry[1:] = last[:-1]
    entry[first] = last[first]
    switched = np.where(idx >= switch_at[piece], 1, 0)
    moving = entry[piece] != last[piece]  # a rising or falling piece that switches
    return np.where(moving, np.where(rising, switched, 1 - switched), last[piece])
