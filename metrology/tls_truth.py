"""The TLS 8+1 class of each vehicle type of the emulator's fleet file: the truth that the
station's second scheme is judged by (issue 11: "with the second scheme's figure stated").

The truth carries the FHWA class of its type (``class``) and the type's name
(``vehicle_type``); TLS 8+1 (BASt, TLS 2012) classes by kind of vehicle, so the mapping is by
type: Pkw 2, Lfw (van up to 3.5 t) 3, Krad 4, Pkw with trailer 5 (a van with a trailer too, as
in ``tests/classify/classify_fleet.py``), Lkw 6, Lkw with trailer 7, Sattel-Kfz 8, Bus 9, and
1 (nk, not classifiable) for the multi-trailer combinations, which TLS 8+1 has no class for
(``configs/classification/tls8p1.toml`` gives them 1 too).  A type not listed has no TLS truth
and is left out of the figure; every type of the shipped fleet file is listed (tested).
"""
from __future__ import annotations

from collections.abc import Mapping
from typing import Any

TLS_OF_TYPE: Mapping[str, int] = {
    "car": 2, "van": 3, "motorcycle": 4,
    "car_trailer1": 5, "car_trailer2": 5, "van_trailer": 5, "van_trailer2": 5,
    "truck2": 6, "su3": 6, "su4": 6, "su3_bouncer": 6, "bus": 9,
    "drawbar": 7, "drawbar5": 7, "drawbar6": 7,
    "semi4": 8, "semi5": 8, "semi6": 8, "semi7": 8, "tanker5": 8,
    "double5": 1, "double6": 1, "double7": 1,
}


def tls_truth(truth: Mapping[str, Any]) -> int | None:
    """The TLS 8+1 class of a truth vehicle (a dict as logged), or None for an unknown type."""
    t = truth.get("vehicle_type")
    return TLS_OF_TYPE.get(str(t)) if t is not None else None
