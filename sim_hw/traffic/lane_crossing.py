"""Whether a vehicle changes lanes *over the array*: the truth label ``lane_change`` (issue 10),
also counted by ``python -m sim_hw.traffic.sumo.volume``.  Here, in the traffic package, so the
label's rule has one home that the site's oracle and the SUMO volume figure both use."""
from __future__ import annotations

import numpy as np

from .geometry import SiteGeometry
from .vehicle import SimVehicle


def _time_at(v: SimVehicle, x: float) -> float:
    return float(v.path.time_at(x))


def changes_lane_over_array(v: SimVehicle, geometry: SiteGeometry, array_x: tuple[float, float],
                             half_track: float) -> bool:
    """Issue 10's lane change over the array: a wheel crosses the first row in one lane and
    the last row in another ("wheels hit one lane's sensors on one row and the next lane's on
    the other").  A manoeuvre under way that keeps every wheel in its lane between the rows
    is not one: no sensor can tell it from a wander."""
    m = v.path
    offsets = (-half_track, half_track) if len(v.axles[0].sides) > 1 else (0.0,)
    for axle in v.axles:
        t0 = _time_at(v, array_x[0] + axle.offset_m)
        t1 = _time_at(v, array_x[1] + axle.offset_m)
        if not (np.isfinite(t0) and np.isfinite(t1)):
            continue
        y0, y1 = (float(y) for y in m.y(np.array([t0, t1])))
        for dy in offsets:
            lanes = geometry.lanes_at(np.array([y0 + dy, y1 + dy]))
            if lanes[0] != lanes[1]:
                return True
    return False
