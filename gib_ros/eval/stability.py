"""The stability classification of one run: which failure, if any, a simulator shows.

:func:`classify` drives a simulator through a tilt that ramps up, is held until it settles
and ramps back, then waits for it to settle again, and labels the run with the first
failure that applies:

* ``non-finite`` : a height became NaN/inf or negative (below -1e-12 m) in some frame;
* ``volume drift``: |volume + spilled - initial| / initial > VOLUME_TOL at some frame;
* ``oscillation`` : on a level container (this and the previous frame level) the potential
  energy (metrics.potential_energy) rose by more than PE_TOL of its value between frames;
* ``no settling`` : res.moved still True within the budget, under the held tilt or after
  the release (K_QUIET quiet frames needed);
* ``too steep``   : settled, but the steepest face (metrics.max_slope_deg over 16
  neighbours, against the gravity it settled under: the held tilt, then level) exceeds the
  angle of repose by more than SLOPE_TOL_DEG (the knight moves read a plane's true slope to
  within 1 - cos 13.3 deg whatever its direction; the 8 axis and diagonal neighbours
  underrate a face whose fall line lies between them by up to 1 - cos 22.5 deg);
* ``stable``      : none of these.

The sweep around the shipped defaults that uses it is :mod:`gib_ros.bench.stability`.
"""
from __future__ import annotations

import math
import time

import numpy as np

from ..core.scene import DEFAULTS
from .metrics import SLOPE_STENCIL, max_slope_deg, potential_energy, volume_drift

LABELS = ("stable", "non-finite", "volume drift", "oscillation", "no settling", "too steep")
VOLUME_TOL = 1e-9          # relative
PE_TOL = 1e-9              # relative rise of the potential energy between two level frames
#: A settled face may stand this much (deg) above the angle of repose (the round-off of a
#: 16-neighbour measure and the settle tolerance; the physics allows none).
SLOPE_TOL_DEG = 1.0
K_QUIET = 3

#: The methods the checks and charts compare: name -> scene fields. "default" is the shipped
#: default; "ts" and "local" are the paper's two models on their own (§III, §II.C).
METHODS = {
    "default": {},
    "ts": {"collapse_model": "ts", "avalanche": False, "collapse_options": {"pace": "frames"}},
    "local": {"collapse_model": "local", "avalanche": False},
}


def collapse_model_of(method) -> str:
    """The collapse model a method (a key of METHODS) uses."""
    return METHODS[method].get("collapse_model", DEFAULTS["collapse_model"])


def tilt_gravity(deg, azimuth_deg=0.0):
    """Unit gravity in the container frame for a tilt of ``deg`` whose downhill direction on
    the bottom is ``azimuth_deg`` from +x towards +y (0: a tilt about the y axis, downhill
    +x)."""
    a, p = math.radians(deg), math.radians(azimuth_deg)
    return (math.sin(a) * math.cos(p), math.sin(a) * math.sin(p), -math.cos(a))


def classify(sim, dt=1.0 / 60.0, tilt_deg=0.0, ramp_s=0.5, hold_s=0.5, max_time_s=30.0,
             max_frames=None, azimuth_deg=0.0):
    """Run ``sim`` through a tilt and label the run (module docstring).

    The tilt of ``tilt_deg`` (deg), downhill towards ``azimuth_deg`` (:func:`tilt_gravity`;
    0: about y), ramps up over ``ramp_s`` (s) and is held for at
    least ``hold_s`` (s) and until the simulator settles under it (the steepest face is
    then measured against that gravity: ``held_slope_deg``); then it ramps back to level
    over ``ramp_s`` and the run waits until the simulator settles again (``max_slope_deg``,
    level). Frames of ``dt`` (s); at most ``max_time_s`` simulated seconds (or
    ``max_frames``) in all. Returns a row dict with "label", "flags" (every failure seen),
    "frames", "settled", "max_slope_deg" (back on the level, over the 8 axis and diagonal
    neighbours), "max_slope16_deg" (the same over 16 neighbours, what the label reads),
    "held_slope_deg" (under the held tilt, over 16 neighbours; None without a tilt),
    "held_settled", "held_settle_s" (simulated seconds from the end of the ramp up to the
    last frame that moved under the held tilt), "settle_s" (the same from the end of the
    ramp back, or from the start without a tilt), "volume_drift", "pe_rise" (largest
    relative rise on level frames), "seconds" (wall time)."""
    c, m = sim.container, sim.material
    budget = max_frames if max_frames is not None else int(math.ceil(max_time_s / dt))
    n_ramp = max(1, int(round(ramp_s / dt))) if tilt_deg else 0
    n_hold = int(round(hold_s / dt)) if tilt_deg else 0
    up = [tilt_deg * (i + 1) / n_ramp for i in range(n_ramp)]
    down = [tilt_deg * (n_ramp - 1 - i) / n_ramp for i in range(n_ramp)]
    flags = set()
    worst_drift, pe_rise, frames = 0.0, 0.0, 0
    prev_pe = potential_energy(sim.heights, c.resolution, m.bulk_density)
    prev_level = True
    t0 = time.perf_counter()

    def frame(angle):
        """One frame at ``angle``; False once a height is bad."""
        nonlocal frames, worst_drift, pe_rise, prev_pe, prev_level
        res = sim.step(gravity=tilt_gravity(angle, azimuth_deg), dt=dt)
        frames += 1
        h = sim.heights
        if not np.all(np.isfinite(h)) or float(h.min()) < -1e-12:
            flags.add("non-finite")
            return None
        drift = abs(volume_drift(sim.volume, sim.initial_volume, sim.spilled))
        worst_drift = max(worst_drift, drift)
        if drift > VOLUME_TOL:
            flags.add("volume drift")
        level = angle == 0.0
        pe = potential_energy(h, c.resolution, m.bulk_density)
        if level and prev_level and pe > prev_pe * (1.0 + PE_TOL) + 1e-300:
            pe_rise = max(pe_rise, (pe - prev_pe) / max(prev_pe, 1e-300))
            flags.add("oscillation")
        prev_pe, prev_level = pe, level
        return res

    def settle(angle, at_least=0):
        """Frames at ``angle`` until K_QUIET quiet frames (after ``at_least`` frames);
        returns (settled, frames up to the last that moved)."""
        quiet, n, last_moved = 0, 0, 0
        while frames < budget:
            res = frame(angle)
            if res is None:
                return False, n
            n += 1
            if res.moved:
                quiet, last_moved = 0, n
            else:
                quiet += 1
            if n >= at_least and quiet >= K_QUIET:
                return True, last_moved
        return False, last_moved

    def steepest(g, stencil=SLOPE_STENCIL):
        return max_slope_deg(sim.heights, c.mask, c.resolution, g, stencil=stencil)

    held_slope, held_settled, held_moving, ok = None, None, 0, True
    for a in up:
        if frames >= budget or frame(a) is None:
            ok = False
            break
    if ok and tilt_deg:
        held_settled, held_moving = settle(tilt_deg, at_least=n_hold)
        if "non-finite" not in flags:
            held_slope = steepest(tilt_gravity(tilt_deg, azimuth_deg))
        for a in down:
            if frames >= budget or frame(a) is None:
                break
    settled, moving = settle(0.0) if "non-finite" not in flags else (False, 0)
    slope, slope16 = ((steepest(None, 8), steepest(None)) if "non-finite" not in flags
                      else (float("nan"), float("nan")))
    if "non-finite" not in flags:
        if not settled or held_settled is False:
            flags.add("no settling")
        limit = m.angle_of_repose_deg + SLOPE_TOL_DEG + 1e-9        # not round-off
        if (settled and slope16 > limit) or (held_settled and held_slope > limit):
            flags.add("too steep")
    label = next((lab for lab in LABELS[1:] if lab in flags), "stable")
    return {"label": label, "flags": sorted(flags), "frames": frames, "settled": settled,
            "max_slope_deg": slope, "max_slope16_deg": slope16, "held_slope_deg": held_slope,
            "held_settled": held_settled,
            "held_settle_s": held_moving * dt if tilt_deg else None,
            "settle_s": moving * dt, "volume_drift": worst_drift, "pe_rise": pe_rise,
            "seconds": time.perf_counter() - t0}
