"""The stability classification of one run: which failure, if any, a simulator shows.

:func:`classify` drives a simulator through a tilt that ramps up, is held and ramps back,
then waits for it to settle, and labels the run with the first failure that applies:

* ``non-finite`` : a height became NaN/inf or negative (below -1e-12 m) in some frame;
* ``volume drift``: |volume + spilled - initial| / initial > VOLUME_TOL at some frame;
* ``oscillation`` : on a level container (this and the previous frame level) the potential
  energy (metrics.potential_energy) rose by more than PE_TOL of its value between frames;
* ``no settling`` : res.moved still True within the frame budget (K_QUIET quiet frames needed);
* ``too steep``   : settled, but the steepest slope (metrics.max_slope_deg, 8 neighbours,
  against true horizontal) exceeds the angle of repose by more than SLOPE_TOL_DEG;
* ``stable``      : none of these.

The sweep around the shipped defaults that uses it is :mod:`gib_ros.bench.stability`.
"""
from __future__ import annotations

import math
import time

import numpy as np

from .metrics import max_slope_deg, potential_energy, volume_drift

LABELS = ("stable", "non-finite", "volume drift", "oscillation", "no settling", "too steep")
VOLUME_TOL = 1e-9          # relative
PE_TOL = 1e-9              # relative rise of the potential energy between two level frames
SLOPE_TOL_DEG = 5.0        # the avalanche angle is "some degrees" above the stop angle (notes)
K_QUIET = 3


def tilt_gravity(deg):
    """Unit gravity in the container frame for a tilt of deg about the y axis (downhill +x)."""
    a = math.radians(deg)
    return (math.sin(a), 0.0, -math.cos(a))


def classify(sim, dt=1.0 / 60.0, tilt_deg=0.0, ramp_s=0.5, max_frames=1500, hold_s=0.5):
    """Run sim through a tilt of tilt_deg (deg) about y that ramps up over ramp_s (s), is
    held for hold_s (s) and ramps back to level over ramp_s, then stays level until it
    settles or max_frames frames have run in all. Returns a row dict with "label" (module
    docstring), "flags" (every failure seen), "frames", "settled", "max_slope_deg",
    "volume_drift", "pe_rise" (largest relative rise on level frames), "seconds"."""
    c, m = sim.container, sim.material
    n_ramp = max(1, int(round(ramp_s / dt))) if tilt_deg else 0
    n_hold = int(round(hold_s / dt)) if tilt_deg else 0
    angles = ([tilt_deg * (i + 1) / n_ramp for i in range(n_ramp)] + [tilt_deg] * n_hold +
              [tilt_deg * (n_ramp - 1 - i) / n_ramp for i in range(n_ramp)])
    flags = set()
    worst_drift, pe_rise, quiet, frames = 0.0, 0.0, 0, 0
    prev_pe = potential_energy(sim.heights, c.resolution, m.bulk_density)
    prev_level = True
    t0 = time.perf_counter()
    while frames < max_frames:
        a = angles[frames] if frames < len(angles) else 0.0
        res = sim.step(gravity=tilt_gravity(a), dt=dt)
        frames += 1
        h = sim.heights
        if not np.all(np.isfinite(h)) or float(h.min()) < -1e-12:
            flags.add("non-finite")
            break
        drift = abs(volume_drift(sim.volume, sim.initial_volume, sim.spilled))
        worst_drift = max(worst_drift, drift)
        if drift > VOLUME_TOL:
            flags.add("volume drift")
        level = a == 0.0
        pe = potential_energy(h, c.resolution, m.bulk_density)
        if level and prev_level and pe > prev_pe * (1.0 + PE_TOL) + 1e-300:
            pe_rise = max(pe_rise, (pe - prev_pe) / max(prev_pe, 1e-300))
            flags.add("oscillation")
        prev_pe, prev_level = pe, level
        if frames >= len(angles):
            quiet = 0 if res.moved else quiet + 1
            if quiet >= K_QUIET:
                break
    settled = quiet >= K_QUIET
    slope = max_slope_deg(sim.heights, c.mask, c.resolution) if "non-finite" not in flags \
        else float("nan")
    if not settled and "non-finite" not in flags:
        flags.add("no settling")
    if settled and slope > m.angle_of_repose_deg + SLOPE_TOL_DEG + 1e-9:   # not round-off
        flags.add("too steep")
    label = next((lab for lab in LABELS[1:] if lab in flags), "stable")
    return {"label": label, "flags": sorted(flags), "frames": frames, "settled": settled,
            "max_slope_deg": slope, "volume_drift": worst_drift, "pe_rise": pe_rise,
            "seconds": time.perf_counter() - t0}
