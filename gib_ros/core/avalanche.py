"""The avalanche stage: no face stays steeper than the angle of repose (issue 8).

Why. The paper's collapse models work on whole areas: the §III TS collapse judges a cone
candidate by its volume (eqs. 4, 5: V_GIB / V_p < 1) and then applies a scaled Gaussian TS
(§III.B); the §II.C rule only moves material away from the container centre. Neither looks at
the slope between two neighbouring cells, so both can leave faces far steeper than repose: the
rim of a squat cylinder, a cliff, a berm left after a tilt. This stage fixes that locally:
wherever a neighbour pair is steeper than the angle of repose theta against the *current*
gravity, material passes downhill until it is not. It belongs to the slope-flow / thermal
erosion family of height-field methods (Musgrave, Kolb & Mace 1989, "The synthesis and
rendering of eroded fractal terrains", thermal weathering; Kim, Pavlov & Johnson 2019,
arXiv:1908.02745, granular slope flow), as does the slow reference solver
(:mod:`gib_ros.eval.reference`); this one is paced in physical time and compiled.

Units: heights h (m) on the container's inside cells (a cell vector, see
:class:`gib_ros.core.container.CellVectors`), cell size dx (m), cell area dx^2, time (s).

The criterion (:func:`repose_thresholds`). A face is judged across 16 neighbour offsets
(:data:`gib_ros.core.container.FLOW_OFFSETS`: the 4 axes, the 4 diagonals and the 8 knight
moves (1, 2), (2, 1), ...), and material moves across them. With the 8 axis and diagonal
ones alone a plane whose fall line lies between an axis and a diagonal (22.5 deg off
both) reads only cos 22.5 deg of its slope on its steepest pair, so it stood at 42.2 deg
when repose is 40 (measured: the physics check's 16-neighbour slope); 16 directions are
at most 13.3 deg from any fall line, which caps it at 40.76 deg, and the settled fields
read 40.03 deg. A knight move passes over two cells (an axis and a diagonal neighbour,
:data:`_VIA`): a blocked cell there holds the pair, so nothing jumps over a blade one
cell thick (one outside the container holds nothing: in a convex container the segment
between two inside cells lies inside).

Gravity acts on the potential phi = h + b, b the tilted bottom
(:func:`gib_ros.core.gravity.cell_bottom`), a plane: across a neighbour
offset o (distance d = |o| dx) the bottom drops by the same db_o for every pair. For the
surface points P_i, P_j = (x, y, h) of a pair, u . P = u_z phi (+ a constant), u = -g/|g|
"up" in the container frame, so the face between them makes the angle
asin(u_z dphi / |P_i - P_j|) with true horizontal, |P_i - P_j|^2 = d^2 + (dphi - db)^2. It
is stable iff u_z dphi <= sin(theta) sqrt(d^2 + (dphi - db)^2): a quadratic in dphi, one
threshold per offset and direction. The small-slope reading dphi <= d tan(theta) (what the
rest of the code measures) is kept too and the smaller threshold T_o taken, so a settled
pair is stable by both measures; on a level pan both are d tan(theta). A bottom steeper
than repose (db_o > T_o) is itself unstable: material on it runs down until a wall or a
pile holds it.

The relaxation (:func:`_frame`), per substep of tau seconds, all fluxes from the same phi
(a Jacobi update: no scan-order bias, a symmetric scene stays symmetric to round-off):

* excess e_ik = phi_i - phi_k - T_o (k the neighbour of i at offset o); only a cell i holding
  material gives, only to an inside (not a wall), unblocked, lower neighbour with
  e_ik > tol (tol = :data:`SETTLE_TOLERANCE` dx): nothing moves uphill, nothing through a
  wall, nothing into or out of a ``blocked`` cell;
* a donor gives to its steepest neighbours, those with e_ik >= e_max / 2, in proportion to
  e_ik (a nearly level neighbour does not throttle the main flow; it moves once the steep
  ones have);
* the advected outflow (pacing below) is limited by *net* changes, not by gross fluxes, so
  material can run through a flowing slope while each cell changes little: with
  L_i = O_i - I_i a cell's net loss and G_k = I_k - O_k its net gain, L_i <= cap_i =
  (1/2) min e_ik over its outgoing pairs and G_k <= (1/2) min e_ik over its incoming ones.
  Both are met exactly by two sweeps of the flow graph, which has no cycle (phi falls along
  every edge): downhill in a topological order, O_i = min(advected, h_i, I_i + cap_i);
  then uphill in the reverse order, the inflows of k scaled down to at most O_k + its gain
  cap (this only lowers the outflows of cells still to come, and never raises a net loss
  already checked). The result depends only on the flow graph, not on the order of cells
  that are not connected by it.

Soundness. Every flux is added to one cell and taken from another: volume is exact to
rounding. O_i <= h_i: heights stay >= 0 (a rounding residue below 0 is clamped). For every
pair that flows, phi_i - phi_k falls by L_i + G_k <= e_ik (a negative L_i or G_k only keeps
it higher), so it ends at or above its threshold: a flowing pair never overshoots, never
reverses. The potential energy E = sum (h^2 / 2 + b h) falls strictly in every substep
that moves anything: with f_p the fluxes and D_p = phi_i - phi_k = T_p + e_p the drops,
dE = -sum f_p D_p + sum_i (I_i - O_i)^2 / 2, and (I_i - O_i)^2 <= |I_i - O_i| (1/2) e_min
<= (1/2) sum over the pairs of i on the side it nets of f_p e_p, so
dE <= -sum_p f_p (D_p - e_p / 2) < 0. So nothing oscillates.

Pacing by physical time. Material leaves a cell at the shallow-flow speed
v_i = c sqrt(g H_i) (c = :data:`FLOW_SPEED_COEFFICIENT`, g = :data:`STANDARD_GRAVITY`),
where H_i is the height of the tallest donor that feeds cell i along the flow graph this
substep, or its own height h_i, or the largest drop it falls through (phi_i - phi_k),
whichever is largest: the front of a collapse runs at the speed its source gives it, not
at the speed of its own thin toe (a speed from the toe's own height made the front, and so
the whole collapse, slower on finer grids), and a thin film on a bottom steeper than
repose runs off at the speed of its fall instead of thinning forever (a film thinner than
tol leaves whole). The flux is h v per
metre of face: the advected outflow is v_i h_i tau / (dx <d>_i), with <d>_i the
excess-weighted mean neighbour distance in cells (the mass moves at v whether it goes to an
axis or a diagonal neighbour). Substeps are always whole: tau = C dx / v_max,
C = :data:`COURANT` (v_max from the tallest donor), each donor moving at most C of a cell. A
frame of dt seconds runs those that fit in dt plus the time the last frame left over, and
carries what is left to the next frame (:attr:`AvalancheState.waiting`): so the sequence of
substeps, and the motion, is the same whatever the frames are (a frame shorter than a
substep may run none; that the next one does not fit is most often known from the tallest
awake cell alone, without the first pass of a substep: :func:`_frame`). A substep cut to
the end of a frame would not do: where a pair is held by its cap (half its excess, above)
rather than by the advected flux, a short substep moves as much as a whole one, so finer
frames collapsed faster (a 3 cm column on a 64^2 grid came within 1 % of its settled shape
in 0.08 s at dt 1/240 s and 0.17 s at 1/60).
The motion thus depends on dt only through when a frame samples it and on dx only through
the grid's own error, and a collapse of height H lasts a multiple of sqrt(H / g). c is
calibrated so that the front of a column of aspect ratio 1 stops in about 2 to 3 sqrt(H / g),
as granular columns do (Lube, Huppert, Sparks & Hallworth 2004, J. Fluid Mech. 508;
Lajeunesse, Mangeney-Castelnau & Vilotte 2004, Phys. Fluids 16); see
:data:`FLOW_SPEED_COEFFICIENT` for the measured figures.

The active region. The kernel visits only awake cells (a list it keeps): a cell that gave,
or poured over its brim, wakes itself for the next substep and those of its 16 neighbours
whose drop towards it it brought over threshold (only that pair of theirs changed, and a
sleeping cell has none over threshold), one that only received wakes itself (its
neighbours' drops towards it fell, so none of them can start to give to it); a cell that
did neither sleeps, unless it is blocked or waits on a blocked neighbour (then it stays
awake, so the pair is seen when the block lifts). Any pair over threshold therefore has its
donor awake (a receiver joins the list when a donor gives to it). Work per substep is
proportional to the awake cells; a settled field costs nothing. (With more than an eighth
of the cells awake, :data:`DENSE_FRACTION_INV`, a substep visits them in cell order, for
the memory cache; that changes sums only at round-off.) Whoever writes heights or changes
gravity wakes the cells (:meth:`Avalanche.wake`, :meth:`Avalanche.wake_all`,
:meth:`Avalanche.wake_changed`; :meth:`Avalanche.set_gravity` wakes all). A change of
height wakes the donor of each pair over threshold it is in, and nothing else
(:func:`_wake_cells`): a layer the slide carries on, or an even write, wakes nothing
(in the large-pan benchmark the cells awake at a frame's end fell from 35,500 to 26,400 on
average with this). In a frame, a change of gravity wakes only the cells that hold material
and have a pair over the new threshold (:meth:`Avalanche.set_orientation`, one compiled
pass, which looks only at cells not awake already): a tilt costs in proportion to what
it sets moving, and faces that keep a margin sleep on.
"""
from __future__ import annotations

import math

import numpy as np

from .cell_blocks import SKIP_BLOCK, block_all_equal, block_all_zero
from .compiled import njit
from .container import AXIS_OFFSETS, DIAGONAL_OFFSETS, FLOW_OFFSETS, no_brim
from .gravity import (LEVEL_GRAVITY, STANDARD_GRAVITY, TIPPED_OVER_DEG, cell_bottom, tipped_over,
                      unit_gravity)

#: c in the flow speed v = c sqrt(g H) (dimensionless). Calibrated on a column of H = R = 3 cm
#: on a level pan (theta 40 deg), as a granular column's front stops at about 3 sqrt(H / g)
#: (Lube et al. 2004; Lajeunesse et al. 2004): with c = 0.33 its front (where h > H / 100)
#: comes within a cell of its final foot after 1.5 sqrt(H / g) on a 128^2 grid and 2.3 on
#: 256^2 (it was 2.0 and 3.0 with 8 neighbour offsets: a knight move carries material
#: further; c = 0.25 would give 2.0 and 2.9 again, but 5.7 to within 1 % on 64^2); the whole
#: field is within 1 % (L1 / volume) of its settled shape after 4.3, 3.5 and 3.4 sqrt(H / g)
#: on 64^2, 128^2 and 256^2, at any dt (``python -m gib_ros.bench.column_front``).
FLOW_SPEED_COEFFICIENT = 0.33

#: Courant fraction C: no donor moves more than C cell lengths in one substep (0, 1].
COURANT = 0.5

#: A pair counts as over threshold when its excess is above this fraction of dx (m / m):
#: a slope error of 1e-3 (0.06 deg at the angle of repose), far below the grid's own error
#: and below what a grain notices. The last per mille of a collapse creeps towards the
#: threshold ever more slowly, and a pile that drains over the rim of a tilted pan feeds it
#: for tens of seconds: at 1e-6 a notch under a held 45 deg tilt had not settled after 30 s,
#: at 1e-3 it settles in seconds. The slide stage (§II.B) stops fluxes below this many dx
#: per substep too (6 um at 6.5 mm cells).
SETTLE_TOLERANCE = 1e-3

#: A cell thinner than this (m) gives all it passes on to its one steepest neighbour: its
#: share of a split would round to nothing (5e-324 m times 0.5 is 0), and it would never move.
FILM_FLOOR = 1e-200

_OFFSETS = FLOW_OFFSETS
#: How many neighbour offsets the relaxation judges and moves material across.
N_OFFSETS = len(_OFFSETS)


def _via(o):
    """The two offsets whose cells the segment to offset o passes over (:data:`_VIA`)."""
    dr, dc = _OFFSETS[o]
    if max(abs(dr), abs(dc)) == 1:
        return o, o
    sr, sc = (dr > 0) - (dr < 0), (dc > 0) - (dc < 0)
    axis = (sr, 0) if abs(dr) == 2 else (0, sc)
    return _OFFSETS.index(axis), _OFFSETS.index((sr, sc))


#: _VIA[o]: the indices of the two offsets whose cells the segment to offset o passes over
#: (an axis and a diagonal one for a knight move, o itself twice for the others): a blocked
#: cell there holds the pair, so nothing jumps over a blade one cell thick.
_VIA = np.array([_via(o) for o in range(len(_OFFSETS))], dtype=np.int64)
if _OFFSETS[:8] != AXIS_OFFSETS + DIAGONAL_OFFSETS or _VIA.max() >= 8:   # _frame's ``near``
    raise ImportError("avalanche: FLOW_OFFSETS must start with the 8 nearest")
#: _OPPOSITE[o]: the index of the offset -o.
_OPPOSITE = np.array([_OFFSETS.index((-dr, -dc)) for dr, dc in _OFFSETS], dtype=np.int64)

#: When more than 1 / DENSE_FRACTION_INV of the cells are awake, a substep visits them in cell
#: order (one pass over the stamps rebuilds the list), so that neighbours share cache lines;
#: below it the list keeps its order and the pass is not paid.
DENSE_FRACTION_INV = 8


def _read_only(a: np.ndarray) -> np.ndarray:
    """``a``, made read-only (in place), for the arrays that states share."""
    a.setflags(write=False)
    return a


def _positive(name: str, value) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name}: must be a number, got {value!r}") from None
    if not math.isfinite(v) or v <= 0.0:
        raise ValueError(f"{name}: must be a finite number > 0, got {value!r}")
    return v


@njit
def _exact_threshold(uz: float, sin_t: float, d: float, db: float) -> float:
    """Largest dphi >= 0 with uz dphi <= sin_t sqrt(d^2 + (dphi - db)^2) holding on all of
    [0, dphi] (inf if it holds for every dphi >= 0). Quadratic A p^2 + B p + C = 0 with
    A = uz^2 - sin_t^2, B = 2 sin_t^2 db, C = -sin_t^2 (d^2 + db^2) < 0."""
    s2 = sin_t * sin_t
    a = uz * uz - s2
    b = 2.0 * s2 * db
    c = -s2 * (d * d + db * db)
    if a == 0.0:
        return -c / b if b > 0.0 else math.inf
    disc = b * b - 4.0 * a * c
    if disc < 0.0:                 # only when a < 0: the face is stable at every dphi
        return math.inf
    q = -0.5 * (b + math.copysign(math.sqrt(disc), b))    # stable roots q / a and c / q
    best = math.inf
    if q != 0.0:
        for r in (q / a, c / q):
            if r > 0.0 and r < best:
                best = r
    return best


@njit
def _thresholds(u, dx, tan_t, offsets, out):
    """T per offset (see :func:`repose_thresholds`) into ``out``; returns the bottom's
    steepest drop across an offset (m, max db >= 0: the plane's b_i - b_k is at most this
    for every pair)."""
    sin_t = tan_t / math.sqrt(1.0 + tan_t * tan_t)
    steepest = 0.0
    for o in range(offsets.shape[0]):
        dr, dc = offsets[o, 0], offsets[o, 1]
        d = math.hypot(dr, dc) * dx
        db = -(u[0] * dc + u[1] * dr) * dx / u[2]
        steepest = max(steepest, db)
        out[o] = min(_exact_threshold(u[2], sin_t, d, db), d * tan_t)
    return steepest


_OFFSET_TABLE = np.array(_OFFSETS, dtype=np.float64)


def repose_thresholds(up, dx: float, tan_repose: float) -> np.ndarray:
    """The largest stable potential drop (m) across each of the 16 neighbour offsets.

    ``up``: "up" in the container frame, u = -g / |g| (3 numbers, any length > 0);
    ``dx``: cell size (m); ``tan_repose``: tan of the angle of repose (> 0).
    Returns T (16,), ordered as ``FLOW_OFFSETS`` (axes, diagonals, knights; drow, dcol; row = y,
    col = x): a pair (i, j = i + offset) is stable iff phi_i - phi_j <= T. T is the smaller
    of the exact criterion against true horizontal, u_z dphi <= sin(theta)
    sqrt(d^2 + (dphi - db)^2), and the small-slope reading dphi <= d tan(theta) (module
    docstring); d = |offset| dx and db = b_i - b_j = -(u_x dcol + u_y drow) dx / u_z is the
    drop of the bottom plane across the offset. Level: T = d tan(theta) for all offsets.
    ValueError for a tipped-over container (tilt past ``TIPPED_OVER_DEG``) or bad numbers.
    """
    u = unit_gravity(up)
    dx = _positive("dx", dx)
    tan_t = _positive("tan_repose", tan_repose)
    if tipped_over(u[2]):
        raise ValueError(f"up: the container is tipped over (tilt past {TIPPED_OVER_DEG} deg), "
                         f"there is no bottom to rest on; got {tuple(up)!r}")
    return pair_thresholds(u, dx, tan_t)


def pair_thresholds(up: np.ndarray, dx: float, tan_repose: float) -> np.ndarray:
    """:func:`repose_thresholds` without its checks, for the frame's stages, whose unit
    ``up`` (a float64 array, not tipped over), ``dx`` and ``tan_repose`` are known good.
    Its first 8 are the axis and diagonal offsets', in the order of ``CellVectors.stencil``."""
    out = np.empty(len(_OFFSETS))
    _thresholds(up, dx, tan_repose, _OFFSET_TABLE, out)
    return out


# -- the compiled kernels ------------------------------------------------------------------

# The small helpers below are written into each kernel as inner functions (numba inlines
# those): a call to a separate compiled function that takes arrays costs a reference-count
# update per array, about 25 ns here, which made the awake-list loops 30 times slower.

@njit
def _frame(h, b, phi, nb, dist, thr, drop, opp, via, blocked, any_blocked, brim, mark, lists,
           state, flux, shares, n_shares, per_cell, indeg, order, donors, keep, changed, snap,
           record, clock, dt, dx, speed_coeff, g, courant, tol, recording):
    """One frame of dt seconds: whole substeps until the next one does not fit in the time
    carried in (``clock[0]``) plus dt, or every cell sleeps; the time left over is carried
    out in ``clock[0]``, and ``clock[1]`` is 1 when a substep waits for it. Cells held
    only by blocked ones keep their time too, up to the longest substep there can be, so
    that when the block lifts the next substep is not starved (a collapse restarting on
    the same cells every pass held a pile at 57 deg for ever); once nothing can flow it is
    0.

    In/out: h (n,), the awake list (``lists[state[0]]`` of ``state[1]`` cells, stamped
    ``state[2]`` in ``mark``), ``state[3]`` (the cells visited: each substep run adds
    the cells on its list, its receivers included), ``snap`` (heights as this stage left
    them). ``brim`` (n,): the height (m) above which a cell pours over the wall (inf
    where it cannot); a cell at its brim is a sink: it takes any inflow, and what rises
    above the brim leaves.
    ``drop``: the bottom's steepest drop across an offset (m, from :func:`_thresholds`);
    ``via`` (:data:`_VIA`) the offsets a knight move passes over, looked at when
    ``any_blocked``. Scratch: phi (n,) (h + b, filled at the start and kept with h: one
    gather a pair instead of two), shares (n, 16) and n_shares (a donor's offsets that get a
    share, the first n_shares[i] of row i), flux (n, 16) (in the same places: their weights,
    then their fluxes), per_cell (n, 8): a cell's share_sum, inscale (what the uphill sweep
    scales its inflows by), rate, hup, cap_out, cap_in and inflow, then indeg, order,
    donors, keep, changed. ``record`` (n, 16) gets
    the fluxes (m) of every substep added when ``recording``. Returns (moved height summed
    over cells (m), substeps run, seconds they simulated, height poured over the brim (m)).
    """
    # a cell's per-substep numbers side by side in one row of ``per_cell`` (one cache line:
    # the downhill sweep visits cells in flow order, not in memory order)
    share_sum = per_cell[:, 0]
    inscale = per_cell[:, 1]
    rate = per_cell[:, 2]
    hup = per_cell[:, 3]
    cap_out = per_cell[:, 4]
    cap_in = per_cell[:, 5]
    inflow = per_cell[:, 6]

    def add(j, stamp, row, count):       # put j on list ``row`` stamped ``stamp`` (once)
        if mark[j] != stamp:
            mark[j] = stamp
            lists[row, count] = j
            count += 1
        return count

    def substep_s(height):               # a substep's length (s) at the speed of height
        return courant * dx / (speed_coeff * math.sqrt(g * height))

    def clear(i):                        # reset cell i's per-substep state
        keep[i] = 0
        changed[i] = 0
        rate[i] = 0.0
        cap_out[i] = 0.0
        cap_in[i] = 0.0
        inflow[i] = 0.0
        indeg[i] = 0
        n_shares[i] = 0
        inscale[i] = 1.0

    n = h.shape[0]
    K = nb.shape[1]
    for j in range(n):                   # the potential, gathered once a pair (not h and b)
        phi[j] = h[j] + b[j]
    excess = np.empty(K)                 # a donor's excess per offset (0: no flow)
    near = np.zeros(8, dtype=np.bool_)   # is its neighbour at each of the 8 nearest blocked
    cur = state[0]
    count = state[1]
    epoch = state[2]
    moved = 0.0
    poured = 0.0
    avail = clock[0] + dt
    t = 0.0
    nsub = 0
    waiting = False
    while count > 0:
        lst = lists[cur]
        # W: a substep that cannot fit waits without A. No donor's speed height (hup,
        # below) exceeds its own height plus the steepest drop of the bottom across an
        # offset (``drop``; phi_k >= b_k), so when even the substep of the tallest awake
        # cell at that height does not fit, and a pair is over threshold (so A would find
        # a donor), A would only fill scratch and wait. The end of most frames is this.
        top = 0.0
        for p in range(count):
            i = lst[p]
            if h[i] > top and not blocked[i]:
                top = h[i]
        if top > 0.0 and (substep_s((top + drop) * (1.0 + 1e-9) + 1e-12)
                          > (avail - t) * (1.0 + 1e-12)):
            for p in range(count):
                i = lst[p]
                hi = h[i]
                if blocked[i] or not hi > 0.0:
                    continue
                phi_i = phi[i]
                for o in range(K):
                    k = nb[i, o]
                    if phi_i - phi[k] - thr[o] > tol and not blocked[k]:
                        waiting = True
                        break
                if waiting:
                    break
            if waiting:
                break
        if count * DENSE_FRACTION_INV > n:   # many awake: visit them in cell order
            q = 0
            for j in range(n):
                if mark[j] == epoch:
                    lst[q] = j
                    q += 1
        for p in range(count):
            clear(lst[p])
        # A: donors (listed in ``donors``, in list order). The weights of the outflow's
        # shares into flux[i] (share = weight / share_sum[i]); rate and the loss cap.
        hmax = 0.0
        nd = 0
        p = 0
        while p < count:
            i = lst[p]
            p += 1
            if blocked[i]:
                keep[i] = 1
                continue
            hi = h[i]
            if hi <= 0.0:
                continue
            phi_i = phi[i]
            emax = 0.0
            waits = False
            for o in range(K):                     # without branches on the data: a wall
                k = nb[i, o]                       # (k == i) has e = -T_o < 0 < tol
                e = phi_i - phi[k] - thr[o]
                over = e > tol
                held = False
                if any_blocked:                    # a knight move (after the 8 nearest)
                    held = blocked[k]              # is held by a blocked cell it passes
                    if o < 8:                      # over too
                        near[o] = held
                    else:
                        held = held | near[via[o, 0]] | near[via[o, 1]]
                waits = waits | (over & held)
                e = e if over & (not held) else 0.0
                excess[o] = e
                emax = max(emax, e)
            if waits:
                keep[i] = 1
            if emax == 0.0:
                continue
            # the steepest, e >= emax / 2, share it in proportion to e (the weight, so the
            # share e / esum needs esum only once the outflow is known: in D)
            half = 0.5 * emax
            esum = 0.0
            emin = emax
            dsum = 0.0
            film = hi < FILM_FLOOR                 # too thin to share: all to the steepest
            chosen = False                         # (the first of them, weight 1)
            fall = 0.0                             # the largest drop it falls through
            m = 0
            for o in range(K):
                e = excess[o]
                if e < half:                       # (0 where no pair is over threshold)
                    continue
                esum += e
                dsum += e * dist[o]
                if e < emin:
                    emin = e
                weight = e
                if film:
                    if e == emax and not chosen:
                        chosen = True
                        weight = 1.0
                    else:
                        continue
                if e + thr[o] > fall:              # the drop phi_i - phi_k of this pair
                    fall = e + thr[o]
                shares[i, m] = o
                flux[i, m] = weight
                m += 1
                k = nb[i, o]
                if mark[k] != epoch:               # a receiver must be on the list
                    count = add(k, epoch, cur, count)
                    clear(k)
                # the receiver's side of the pair: its donors and its gain cap
                if indeg[k] == 0 or 0.5 * e < cap_in[k]:
                    cap_in[k] = 0.5 * e
                if h[k] >= brim[k]:                # full to the brim: what comes pours out
                    cap_in[k] = math.inf
                indeg[k] += 1
            cap_out[i] = 0.5 * emin
            share_sum[i] = 1.0 if film else esum
            n_shares[i] = m
            donors[nd] = i
            nd += 1
            rate[i] = hi * esum / (dx * dsum)      # m/m: times the speed, m/s of height
            hup[i] = hi if hi > fall else fall
            if hup[i] > hmax:
                hmax = hup[i]
        if hmax > 0.0:                             # else nothing can flow
            tau = substep_s(hmax)
            if tau > (avail - t) * (1.0 + 1e-12):  # it does not fit: it waits for the next
                waiting = True                     # frame (the list stays as it is; only
                break                              # scratch was written)
            # D: downhill (a topological order of the flow graph, which has no cycle: phi falls
            # along every edge): outflow = min(advected, inflow + loss cap). A donor done pushes
            # its fluxes, and the height it is fed from, on to its receivers.
            head = 0
            tail = 0
            for q in range(nd):                        # the sources: donors fed by none
                i = donors[q]
                if indeg[i] == 0:
                    order[tail] = i
                    tail += 1
            while head < tail:
                i = order[head]
                head += 1
                # a receiver that gives nothing: only a donor has a loss cap (half an excess
                # > tol; its rate may have underflowed to 0 on a film of 1e-300 m)
                if cap_out[i] == 0.0:
                    continue
                advected = speed_coeff * math.sqrt(g * hup[i]) * rate[i] * tau
                if h[i] - advected <= tol:             # a film thinner than tol leaves whole
                    advected = h[i]
                out = min(h[i], advected, inflow[i] + cap_out[i])
                per_weight = out / share_sum[i]
                for r in range(n_shares[i]):
                    o = shares[i, r]
                    f = flux[i, r] * per_weight
                    flux[i, r] = f
                    k = nb[i, o]
                    if f > 0.0:
                        inflow[k] += f
                        if hup[i] > hup[k]:
                            hup[k] = hup[i]
                    indeg[k] -= 1
                    if indeg[k] == 0:
                        order[tail] = k
                        tail += 1
            # U: uphill (the reverse order): inflow <= outflow + gain cap, scaling the inflows
            # (a cell's donors come before it in the order, so its inflow is still as pushed;
            # its receivers come after it, so their scales are final: its outflows are).
            for q in range(tail - 1, -1, -1):
                k = order[q]
                if cap_in[k] == 0.0:
                    continue
                allowed = cap_in[k]
                for r in range(n_shares[k]):
                    allowed += flux[k, r] * inscale[nb[k, shares[k, r]]]
                if inflow[k] > allowed:
                    inscale[k] = allowed / inflow[k]
            # C: apply (every flux from the same heights: the order of the additions does not
            # matter); ``changed`` notes 1 for a cell that received, 2 for one that gave.
            for q in range(nd):
                i = donors[q]
                out = 0.0
                for r in range(n_shares[i]):
                    k = nb[i, shares[i, r]]
                    f = flux[i, r] * inscale[k]
                    if f > 0.0:
                        out += f
                        h[k] += f
                        phi[k] = h[k] + b[k]
                        changed[k] |= 1
                if out > 0.0:
                    h[i] -= out
                    phi[i] = h[i] + b[i]
                    changed[i] |= 2
                    moved += out
            if recording:
                for q in range(nd):
                    i = donors[q]
                    for r in range(n_shares[i]):
                        o = shares[i, r]
                        record[i, o] += flux[i, r] * inscale[nb[i, o]]
        # the next substep's cells: one that gave or received (its height clamped at 0 and
        # at its brim, and remembered), a blocked or waiting one (when nothing could flow,
        # only those); one that gave or poured over the brim wakes those of its neighbours
        # whose pair towards it it brought over threshold (their other pairs did not change,
        # and a sleeping cell has none over it), so they give now. One that only received
        # wakes none: its neighbours' drops towards it fell, and it gives to them, if at all,
        # from its own place on the list.
        n2 = 0
        for p in range(count):
            i = lst[p]
            if changed[i] or keep[i]:
                n2 = add(i, epoch + 1, 1 - cur, n2)
            if changed[i]:
                if h[i] < 0.0:
                    h[i] = 0.0
                elif h[i] > brim[i]:             # what rises above the brim pours out:
                    poured += h[i] - brim[i]     # it may end lower than it began (the
                    h[i] = brim[i]               # slide or a collapse left it above the
                    changed[i] |= 2              # brim), so it wakes its neighbours too
                phi[i] = h[i] + b[i]
                snap[i] = h[i]
        for p in range(count):           # then the wakes, once the cells that stay are
            i = lst[p]                   # stamped (most neighbours are: one look each)
            if changed[i] & 2:           # it fell: a neighbour whose pair towards it
                phi_i = phi[i]           # is now over threshold may give to it
                for o in range(K):
                    j = nb[i, o]
                    if (mark[j] != epoch + 1 and j != i and h[j] > 0.0
                            and phi[j] - phi_i - thr[opp[o]] > tol):
                        n2 = add(j, epoch + 1, 1 - cur, n2)
        listed = count                   # the cells this substep visited
        cur = 1 - cur
        count = n2
        epoch += 1
        if hmax == 0.0:
            break
        nsub += 1
        t += tau
        state[3] += listed
    if waiting:
        clock[0] = max(0.0, avail - t)
    elif count > 0:                    # held by blocked cells: keep up to one substep's time
        low = thr[0]                   # a donor's drop is at least its threshold, so no
        for o in range(1, K):          # substep is longer than at the lowest one
            low = min(low, thr[o])
        longest = substep_s(low) if low > 0.0 else math.inf
        clock[0] = min(max(0.0, avail - t), longest)
    else:
        clock[0] = 0.0
    clock[1] = 1.0 if waiting else 0.0
    state[0] = cur
    state[1] = count
    state[2] = epoch
    return moved, nsub, t, poured


#: What :func:`_wake_cells` wakes: the cells it is given, the cells a change of height can
#: set moving, those with a pair over threshold, or both kinds (one pass for the two).
WAKE_GIVEN, WAKE_CHANGED, WAKE_UNSTABLE, WAKE_CHANGED_OR_UNSTABLE = 0, 1, 2, 3


@njit
def _wake_cells(mode, where, h, snap, b, phi, nb, opp, thr, tol, mark, lists, state):
    """Wake cells (put them on the awake list), by ``mode`` (``phi``: scratch for the
    potential h + b):

    * WAKE_GIVEN: the cells ``where`` (indices) and their 16 neighbours;
    * WAKE_CHANGED: for every cell whose height differs from ``snap`` (what this stage last
      left), the donor of each of its pairs over threshold, either way (excess
      phi_i - phi_k - T_o > ``tol`` with material in the donor i; ``b`` the bottom, ``thr``
      the thresholds, ``opp`` the index of the opposite offset): the cell itself for a pair
      out of it, the neighbour for a pair into it; ``snap`` takes the new heights;
    * WAKE_UNSTABLE: every cell that holds material and has a pair over threshold (the
      donor of it: only that cell), looked at only if it is not awake already: after a
      change of gravity, the cells that can move now;
    * WAKE_CHANGED_OR_UNSTABLE: both (a frame whose gravity changed after heights were
      written): that is WAKE_UNSTABLE, and ``snap`` takes the new heights.

    Only a donor needs to be awake: the relaxation puts a receiver on the list when a donor
    gives to it, and every pair that no height change touched is as this stage left it (a
    pair over threshold with its donor awake). A change that sets nothing moving (a layer
    slid on, an even write) therefore wakes nothing. One pass; returns how many cells it
    found: given, changed or with a pair over threshold (with WAKE_UNSTABLE and
    WAKE_CHANGED_OR_UNSTABLE, of those it looked at)."""
    def add(j, stamp, row, count):       # put j on list ``row`` stamped ``stamp`` (once)
        if mark[j] != stamp:
            mark[j] = stamp
            lists[row, count] = j
            count += 1
        return count

    K = nb.shape[1]
    cur = state[0]
    count = state[1]
    epoch = state[2]
    found = 0
    n = where.size if mode == WAKE_GIVEN else h.size
    if mode == WAKE_UNSTABLE or mode == WAKE_CHANGED_OR_UNSTABLE:
        for j in range(n):               # every cell is looked at: the potential first
            phi[j] = h[j] + b[j]
    # blocks with nothing to look at are skipped whole (:mod:`gib_ros.core.cell_blocks`):
    # with WAKE_CHANGED those no height of which changed, with WAKE_UNSTABLE those without
    # material (no donor), with both those that are both
    skip_unchanged = mode == WAKE_CHANGED or mode == WAKE_CHANGED_OR_UNSTABLE
    skip_empty = mode == WAKE_UNSTABLE or mode == WAKE_CHANGED_OR_UNSTABLE
    full = n - n % SKIP_BLOCK if mode != WAKE_GIVEN else 0
    skip = np.empty(full // SKIP_BLOCK, dtype=np.bool_)   # in a pass of its own, so that
    for q in range(skip.size):                            # its tests are vectorized
        start = q * SKIP_BLOCK
        skip[q] = ((not skip_empty or block_all_zero(h, start))       # the cheaper
                   and (not skip_unchanged or block_all_equal(h, snap, start)))  # first
    p = 0
    while p < n:
        if p < full and p % SKIP_BLOCK == 0 and skip[p // SKIP_BLOCK]:
            p += SKIP_BLOCK
            continue
        i = where[p] if mode == WAKE_GIVEN else p
        p += 1
        over = mode == WAKE_GIVEN
        changed = False
        if not over:
            if mode != WAKE_UNSTABLE:
                changed = h[i] != snap[i]
                if changed:
                    snap[i] = h[i]
                elif mode == WAKE_CHANGED:
                    continue
            # a pair over threshold: out of i if it holds material; with WAKE_CHANGED also
            # into i, from a neighbour holding material (a wall, k == i, is never over it)
            hi = h[i]
            if mode == WAKE_CHANGED:
                phi_i = hi + b[i]
                for o in range(K):
                    k = nb[i, o]
                    phi_k = h[k] + b[k]
                    if hi > 0.0 and phi_i - phi_k - thr[o] > tol:
                        over = True
                    if h[k] > 0.0 and phi_k - phi_i - thr[opp[o]] > tol:
                        count = add(k, epoch, cur, count)    # the donor of a pair into i
            elif hi > 0.0 and mark[i] != epoch:   # only out of i (an awake i needs no
                phi_i = phi[i]               # look): the largest excess, one gather a pair
                most = -math.inf             # and no branch
                for o in range(K):
                    most = max(most, phi_i - phi[nb[i, o]] - thr[o])
                over = most > tol
        if over or changed:
            found += 1
        if over:                         # i, and for a given cell its 16 neighbours
            count = add(i, epoch, cur, count)
            if mode == WAKE_GIVEN:
                for o in range(K):
                    count = add(nb[i, o], epoch, cur, count)
    state[1] = count
    return found


# -- the Python face ---------------------------------------------------------------------

class AvalancheState:
    """The avalanche's share of the simulation state: the awake list, what this stage last
    left (to see what others wrote), and the gravity it works under (the bottom b and the
    thresholds). :meth:`copy` gives an independent one; see :class:`Avalanche`."""

    def __init__(self, n: int):
        self.mark = np.zeros(n, dtype=np.int64)
        self.lists = np.zeros((2, n), dtype=np.int32)           # cell indices
        # list in use, count, epoch, visits (cells listed in the substeps run so far)
        self.counters = np.array([0, 0, 1, 0], dtype=np.int64)
        self.snap = np.zeros(n)
        self.snap_valid = False           # the heights this stage last left, once it ran
        self.b = _read_only(np.zeros(n))  # the tilted bottom (m), shared, never written
        self.thr = np.zeros(N_OFFSETS)
        self.drop = 0.0                   # the bottom's steepest drop across an offset (m)
        self.tan = None
        self.tipped = False
        self.gravity = None
        self.source = None                # the Orientation b and thr were computed for
        self.clock = np.zeros(2)          # s carried to the next frame, a substep waits (1/0)

    def copy(self) -> "AvalancheState":
        """An independent copy (a read-only array, the bottom, is shared: nothing writes it)."""
        new = AvalancheState.__new__(AvalancheState)
        new.__dict__.update({k: (v.copy() if isinstance(v, np.ndarray) and v.flags.writeable
                                 else v)
                             for k, v in self.__dict__.items()})
        return new

    @property
    def n_awake(self) -> int:
        """How many cells the next substep visits."""
        return int(self.counters[1])

    @property
    def visits(self) -> int:
        """Cell-substeps so far: every substep run adds the cells it visited (those listed
        awake and the receivers it added), the stage's work (the large-pan benchmark's cost
        per cell-substep)."""
        return int(self.counters[3])

    @property
    def settled(self) -> bool:
        """True when every cell sleeps (no pair over threshold outside blocked areas)."""
        return self.counters[1] == 0

    @property
    def waiting(self) -> bool:
        """True when material flows but its next substep did not fit in the last frame: the
        time left over is carried to the next frame."""
        return self.clock[1] > 0.0


class Avalanche:
    """The avalanche stage bound to one container: its tables and scratch buffers, and
    (for use on its own) one :class:`AvalancheState`.

    ``Avalanche(container, tan_repose, gravity=LEVEL_GRAVITY)``: ``container`` a
    :class:`gib_ros.core.container.Container` (its inside cells, cell size and centre),
    ``tan_repose`` the tangent of the angle of repose, ``gravity`` in the container frame
    (any length > 0). ``speed_coefficient`` (c of v = c sqrt(g h)) and ``courant`` (C) are
    the pacing (module docstring). All cells start awake.

    Per frame: ``moved = av.step(h, dt, blocked=None)`` on the cell vector ``h`` (float64,
    (n,), changed in place), returning the volume moved (m^3, each transfer counted once).
    After writing heights elsewhere, call :meth:`wake` (those cells),
    :meth:`wake_changed` (compares with what this stage left) or :meth:`wake_all`.
    Every method takes an optional ``state`` (an :class:`AvalancheState` of
    :meth:`new_state`): the simulator keeps one per simulation state and passes it; without
    it the object's own :attr:`state` is used.
    """

    def __init__(self, container, tan_repose: float, gravity=LEVEL_GRAVITY,
                 speed_coefficient: float = FLOW_SPEED_COEFFICIENT,
                 courant: float = COURANT, pours_at_rim: bool = False):
        cells = container.cells
        self.container = container
        self.n = cells.n
        self.dx = float(container.resolution)
        self.cell_area = self.dx * self.dx
        self.speed_coefficient = _positive("speed_coefficient", speed_coefficient)
        courant = _positive("courant", courant)
        if courant > 1.0:
            raise ValueError(f"courant: must be in (0, 1], got {courant!r}")
        self.courant = courant
        self.tan_repose = _positive("tan_repose", tan_repose)
        n = self.n
        # the kernel's tables and scratch, as small as their values allow (cell indices in
        # int32, offsets in int8): the downhill sweep visits the cells in flow order, not in
        # memory order, and on a large pan their bytes decide its speed
        self._nb = np.ascontiguousarray(cells.flow_stencil.T, dtype=np.int32)
        self._dist = np.asarray(cells.flow_distance, dtype=np.float64)
        self._flux = np.zeros((n, N_OFFSETS))
        self._per_cell = np.zeros((n, 8))      # share_sum, inscale, rate, hup, caps, inflow
        self._shares = np.zeros((n, N_OFFSETS), dtype=np.int8)
        self._n_shares = np.zeros(n, dtype=np.int8)
        self._phi = np.zeros(n)
        self._indeg = np.zeros(n, dtype=np.int32)
        self._order = np.zeros(n, dtype=np.int32)
        self._donors = np.zeros(n, dtype=np.int32)
        self._keep = np.zeros(n, dtype=np.uint8)
        self._changed = np.zeros(n, dtype=np.uint8)
        self._unblocked = np.zeros(n, dtype=np.bool_)
        # the height a cell pours out above (m)
        self._brim = container.brim if pours_at_rim else no_brim(n)
        self._record = np.zeros((1, N_OFFSETS))
        self._no_indices = np.zeros(0, dtype=np.int64)
        self._level = cells.level_bottom          # the bottom of a level container
        self.substeps = 0
        self.elapsed = 0.0
        self.poured = 0.0
        self.state = self.new_state(gravity)

    def new_state(self, gravity=LEVEL_GRAVITY) -> AvalancheState:
        """A fresh state under ``gravity``, every cell awake."""
        st = AvalancheState(self.n)
        self.set_gravity(gravity, state=st)
        return st

    def _st(self, state):
        return self.state if state is None else state

    # -- configuration -----------------------------------------------------------------
    def set_gravity(self, gravity, tan_repose: float | None = None, state=None):
        """New gravity (container frame, any length > 0) and, if given, tan(angle of
        repose); recomputes the bottom b and the thresholds and wakes every cell.
        ValueError naming the argument for bad input (nothing changes then). A container
        tipped past ``TIPPED_OVER_DEG`` has no bottom: the stage then does nothing."""
        st = self._st(state)
        g = unit_gravity(gravity)
        tan_t = self.tan_repose if tan_repose is None else _positive("tan_repose", tan_repose)
        b = cell_bottom(g, self.container.cells)
        self._apply_gravity(st, g, unit_gravity(-g), None if b is None else _read_only(b),
                            b is None, tan_t)
        self.wake_all(st)

    def set_orientation(self, orientation, h, state):
        """:meth:`set_gravity` for the frame: ``orientation`` a
        :class:`gib_ros.core.gravity.Orientation` (gravity already a unit vector, its
        bottom b already computed: nothing is validated or computed twice), ``h`` the heights;
        wakes only the cells that the new gravity sets moving (every cell before this stage
        first ran, or when tipped)."""
        st = state
        self._apply_orientation(orientation, st)
        if not st.snap_valid or st.tipped:
            self.wake_all(st)
        else:
            self._wake_unstable(h, st)

    def _reorient(self, orientation, h, st):
        """The frame's :meth:`set_orientation` and :meth:`wake_changed` in one: new gravity,
        then the cells it sets moving and those whose height changed since this stage last
        ran are woken, in one pass (a fresh state starts, :meth:`start`)."""
        self._apply_orientation(orientation, st)
        if not st.snap_valid:
            self.start(h, st)
        elif st.tipped:
            self.wake_all(st)
            self._wake_changed(h, st)
        else:
            self._wake_pass(WAKE_CHANGED_OR_UNSTABLE, h, st)

    def _apply_orientation(self, orientation, st):
        """:meth:`_apply_gravity` of a frame's :class:`gib_ros.core.gravity.Orientation`."""
        self._apply_gravity(st, orientation.gravity, orientation.up, orientation.b,
                            orientation.tipped, self.tan_repose)

    def _apply_gravity(self, st, gravity, up, b, tipped, tan_t):
        """Store a unit ``gravity`` in ``st``: the bottom ``b`` (None: level, or no bottom
        when ``tipped``; read-only, and ``st`` shares it) and the thresholds for the unit
        ``up``. The kernels read ``st.b`` always read-only (one compiled type), and a
        tilted frame copies no bottom."""
        st.tipped = tipped
        if not tipped:
            st.b = self._level if b is None else b
            st.drop = _thresholds(up, self.dx, tan_t, _OFFSET_TABLE, st.thr)
        st.gravity = gravity
        st.tan = tan_t

    def thresholds(self, state=None) -> np.ndarray:
        """T (16,) (m), the largest stable potential drop per offset (a copy)."""
        return self._st(state).thr.copy()

    def bottom(self, state=None) -> np.ndarray:
        """b (n,) (m), the tilted bottom this stage uses (a copy)."""
        return self._st(state).b.copy()

    @property
    def neighbours(self) -> np.ndarray:
        """(n, 16) int32: the neighbour cell of each cell at each offset of
        ``FLOW_OFFSETS`` (the cell itself at a wall): a read-only view of the table the
        kernel reads."""
        view = self._nb.view()
        view.setflags(write=False)
        return view

    @property
    def tolerance(self) -> float:
        """The excess (m) below which a pair counts as settled: SETTLE_TOLERANCE * dx."""
        return SETTLE_TOLERANCE * self.dx

    @property
    def tipped(self) -> bool:
        """True when gravity has no bottom to rest on (the stage does nothing)."""
        return self.state.tipped

    # -- the awake cells -----------------------------------------------------------------
    @property
    def n_awake(self) -> int:
        """How many cells the next substep visits (own state)."""
        return self.state.n_awake

    @property
    def settled(self) -> bool:
        """True when every cell sleeps (own state)."""
        return self.state.settled

    @property
    def visits(self) -> int:
        """Cell-substeps run so far (own state, :attr:`AvalancheState.visits`)."""
        return self.state.visits

    def awake(self, state=None) -> np.ndarray:
        """Indices of the awake cells (a copy, in list order)."""
        st = self._st(state)
        return st.lists[st.counters[0], :st.counters[1]].copy()

    def wake_all(self, state=None):
        """Wake every cell (after writing heights everywhere or changing gravity)."""
        st = self._st(state)
        st.counters[2] += 1
        st.mark[:] = st.counters[2]
        st.lists[st.counters[0], :] = np.arange(self.n)
        st.counters[1] = self.n

    def wake(self, where, state=None):
        """Wake cells and their 16 neighbours: ``where`` a bool cell mask (n,) or indices."""
        st = self._st(state)
        w = np.asarray(where)
        if w.dtype == np.bool_:
            if w.shape != (self.n,):
                raise ValueError(f"where: a cell mask must have shape ({self.n},), "
                                 f"got {w.shape}")
            idx = np.flatnonzero(w)
        else:
            if w.size and (not np.issubdtype(w.dtype, np.integer)
                           or w.min() < 0 or w.max() >= self.n):
                raise ValueError(f"where: cell indices must be integers in [0, {self.n})")
            idx = w.reshape(-1)
        _wake_cells(WAKE_GIVEN, idx.astype(np.int64), st.snap, st.snap, st.b, self._phi,
                    self._nb, _OPPOSITE, st.thr, 0.0, st.mark, st.lists, st.counters)

    def wake_changed(self, h, state=None) -> int:
        """Wake the donor of every pair over threshold that has a cell whose height differs
        from what this stage last left (the cell or its neighbour), and remember the new
        heights; one pass over all cells. Returns how many differed.
        Before the first step there is nothing to compare with: it wakes all."""
        return self._wake_changed(self._check_h(h), self._st(state))

    def _wake_changed(self, h, st) -> int:
        """:meth:`wake_changed` on heights already checked."""
        if not st.snap_valid:
            st.snap[...] = h
            st.snap_valid = True
            self.wake_all(st)
            return self.n
        return int(self._wake_pass(WAKE_CHANGED, h, st))

    def _wake_unstable(self, h, st):
        """Wake the cells of ``h`` with a pair over threshold (the donors: no neighbours)."""
        return self._wake_pass(WAKE_UNSTABLE, h, st)

    def _wake_pass(self, mode, h, st):
        """One :func:`_wake_cells` pass over every cell (``mode``: WAKE_CHANGED,
        WAKE_UNSTABLE or WAKE_CHANGED_OR_UNSTABLE) on the heights ``h``; how many it found."""
        return _wake_cells(mode, self._no_indices, h, st.snap, st.b, self._phi, self._nb,
                           _OPPOSITE, st.thr, self.tolerance, st.mark, st.lists, st.counters)

    def start(self, h, state=None) -> int:
        """Begin on the heights ``h`` with a fresh state: they become what this stage left,
        and only the donors of the pairs over threshold are awake, instead of every cell (a
        cell without such a pair would only fall asleep in the first substep). Returns how
        many cells are awake."""
        st = self._st(state)
        h = self._check_h(h)
        st.snap[...] = h
        st.snap_valid = True
        st.counters[1] = 0
        st.counters[2] += 1                     # a new epoch: no cell is on the list
        st.clock[:] = 0.0
        if st.tipped:
            return 0
        self._wake_unstable(h, st)
        return st.n_awake

    # -- one frame -----------------------------------------------------------------------
    def _check_h(self, h):
        if not isinstance(h, np.ndarray) or h.dtype != np.float64 or h.shape != (self.n,):
            raise ValueError(f"h: must be a float64 cell vector of shape ({self.n},), got "
                             f"{type(h).__name__} {getattr(h, 'dtype', '')} "
                             f"{getattr(h, 'shape', '')}")
        if not h.flags.c_contiguous or not h.flags.writeable:
            raise ValueError("h: must be a contiguous, writeable array (it is changed in place)")
        return h

    def step(self, h, dt: float, blocked=None, record: bool = False, state=None) -> float:
        """Advance ``dt`` seconds on the cell vector ``h`` (m, changed in place).

        ``blocked``: optional bool cell mask (n,): cells that neither give nor receive in
        this frame (a collapse in progress owns them). ``record``: add every substep's
        fluxes (m, per donor and offset) to :attr:`recorded` (zeroed first), for tests.
        Returns the volume moved (m^3). Sets :attr:`substeps` and :attr:`elapsed` (s the
        substeps simulated: whole substeps only, the rest of dt carried to the next step,
        see :attr:`AvalancheState.waiting`). ValueError naming the argument for bad
        input (nothing changes then)."""
        st = self._st(state)
        h = self._check_h(h)
        dt = _positive("dt", dt)
        if blocked is None:
            blk = self._unblocked
        else:
            blk = np.asarray(blocked)
            if blk.dtype != np.bool_ or blk.shape != (self.n,):
                raise ValueError(f"blocked: must be a bool cell mask of shape ({self.n},), got "
                                 f"{blk.dtype} {blk.shape}")
        if record:
            if self._record.shape != (self.n, N_OFFSETS):
                self._record = np.zeros((self.n, N_OFFSETS))
            else:
                self._record[...] = 0.0
        return self._advance(h, dt, blk, st, record)[0]

    def _advance(self, h, dt, blk, st, record=False) -> tuple:
        """:meth:`step` on arguments already checked (``blk`` a bool cell mask); returns
        (volume moved, volume poured over the rim) in m^3."""
        if not st.snap_valid:
            st.snap[...] = h
            st.snap_valid = True
        if st.tipped or st.counters[1] == 0:
            self.substeps, self.elapsed, self.poured = 0, 0.0, 0.0
            return 0.0, 0.0
        moved, nsub, t, poured = _frame(
            h, st.b, self._phi, self._nb, self._dist, st.thr, st.drop, _OPPOSITE, _VIA, blk,
            blk is not self._unblocked, self._brim, st.mark, st.lists, st.counters, self._flux,
            self._shares, self._n_shares, self._per_cell, self._indeg, self._order, self._donors,
            self._keep, self._changed, st.snap, self._record, st.clock, dt, self.dx,
            self.speed_coefficient, STANDARD_GRAVITY, self.courant, self.tolerance, record)
        self.substeps = int(nsub)
        self.elapsed = float(t)
        self.poured = float(poured) * self.cell_area
        return float(moved) * self.cell_area, self.poured

    @property
    def recorded(self) -> np.ndarray:
        """(n, 16) fluxes (m) summed over the substeps of the last ``step(record=True)``:
        row i, column o is what cell i gave to its neighbour at offset o."""
        return self._record.copy()


def avalanche_stage(scene, state, dt: float, blocked=None) -> tuple:
    """The avalanche stage of a frame: after the collapse model, every face left steeper
    than repose against the current gravity relaxes (module docstring) for ``dt`` seconds,
    outside ``blocked`` (the cells of a collapse in progress). What it brings over the
    rim's brim pours out and is added to ``state.spilled``. Returns (volume moved, volume
    poured) in m^3; (0, 0) when the scene has no avalanche."""
    kernel, st = scene.avalanche, state.avalanche
    if kernel is None:
        return 0.0, 0.0
    if st.source is not state.orientation:           # gravity changed: new thresholds; wake
        kernel._reorient(state.orientation, state.h, st)   # what it sets moving and what
        st.source = state.orientation                 # slide, collapse, pour wrote
    elif not st.snap_valid:                           # a fresh state: wake what can move
        kernel.start(state.h, st)
    else:
        kernel._wake_changed(state.h, st)             # what slide, collapse, pour wrote
    # the state's own heights, the frame's checked dt and a cell mask built by the frame:
    # nothing to validate again
    moved, poured = kernel._advance(state.h, dt,
                                    kernel._unblocked if blocked is None else blocked, st)
    state.spilled += poured
    return moved, poured


__all__ = ["Avalanche", "AvalancheState", "COURANT", "FLOW_SPEED_COEFFICIENT", "SETTLE_TOLERANCE",
           "avalanche_stage", "pair_thresholds", "repose_thresholds"]
