"""One-third-octave bands (IEC 61260-1 / ANSI S1.11, base 10) and tones put into them.

The band centres and edges come from ``pyoctaveband`` (PyOctaveBand, now published as
``phonometry``, which is tested against IEC 61260-1 and IEC 61672-1): its
``getansifrequencies(3, [20, 20000])`` gives the exact base-10 mid-band frequencies
f_m = 1000 x 10^(x/10) Hz, the edges f_m x 10^(-+1/20) and the nominal labels. ``phonometry``
itself needs Python >= 3.13; ``pyoctaveband`` 2.0 is the same code for the Python this project
supports (>= 3.11), and its later releases install ``phonometry`` and keep the import working.

The frequency weighting is the IEC 61672-1 closed form of :func:`engine.acoustics.metrics.
a_weighting_db`, the same function the tonal path applies per harmonic, evaluated here at the
exact band centres (the standard's convention for band levels). The library's weighting is a
time-domain filter for sampled signals, which the spectra here are not.

A tone belongs to the band whose edges contain its frequency, lower edge included
(:func:`tones_to_bands`).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from ...typing import ArrayLike, FloatArray, IntArray
from ..metrics import a_weighting_db

F_MIN_HZ = 20.0
F_MAX_HZ = 20000.0


@dataclass(frozen=True, eq=False)
class ThirdOctaveBands:
    """centre_hz (exact base-10 mid-band), lower_hz, upper_hz, nominal_hz (the labels)."""

    centre_hz: FloatArray
    lower_hz: FloatArray
    upper_hz: FloatArray
    nominal_hz: FloatArray

    @property
    def n_bands(self) -> int:
        return int(self.centre_hz.size)

    @property
    def a_weighting_db(self) -> FloatArray:
        """A(f) at the exact band centres, IEC 61672-1."""
        return a_weighting_db(self.centre_hz)


def _nominal(label: str) -> float:
    return float(label[:-1]) * 1e3 if label.endswith("k") else float(label)


@lru_cache(maxsize=8)
def third_octave_bands(f_min_hz: float = F_MIN_HZ, f_max_hz: float = F_MAX_HZ) -> ThirdOctaveBands:
    """The one-third-octave bands whose centres lie in [f_min_hz, f_max_hz] (20 Hz - 20 kHz by
    default: 31 bands)."""
    from pyoctaveband import getansifrequencies

    centre, lower, upper, labels = getansifrequencies(3, limits=[f_min_hz, f_max_hz])
    c = np.asarray(centre, dtype=float)
    keep = (c >= f_min_hz * 10 ** (-1 / 20)) & (c <= f_max_hz * 10 ** (1 / 20))
    bands = ThirdOctaveBands(
        centre_hz=c[keep],
        lower_hz=np.asarray(lower, dtype=float)[keep],
        upper_hz=np.asarray(upper, dtype=float)[keep],
        nominal_hz=np.array([_nominal(s) for s in labels], dtype=float)[keep],
    )
    for arr in (bands.centre_hz, bands.lower_hz, bands.upper_hz, bands.nominal_hz):
        arr.setflags(write=False)
    return bands


def band_index(frequency_hz: ArrayLike, bands: ThirdOctaveBands) -> IntArray:
    """Index of the band with lower <= f < upper, or -1 outside every band."""
    f = np.asarray(frequency_hz, dtype=float)
    idx = np.searchsorted(bands.lower_hz, f, side="right") - 1
    inside = (idx >= 0) & (f < bands.upper_hz[np.clip(idx, 0, bands.n_bands - 1)])
    out: IntArray = np.where(inside, idx, -1)
    return out


def tones_to_bands(
    mean_square_pa2: ArrayLike, frequency_hz: ArrayLike, bands: ThirdOctaveBands
) -> FloatArray:
    """Band mean squares (..., n_bands) of tones with mean squares (..., n_tones) at
    ``frequency_hz`` (n_tones,): each tone adds to the band that contains it; tones outside
    every band are dropped."""
    idx = band_index(frequency_hz, bands)
    member = (idx[:, None] == np.arange(bands.n_bands)[None, :]).astype(float)
    out: FloatArray = np.asarray(mean_square_pa2, dtype=float) @ member
    return out
