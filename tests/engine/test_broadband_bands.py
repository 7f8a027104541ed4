"""One-third-octave bands (IEC 61260-1 base 10) and the A-weighting at their centres."""

from __future__ import annotations

import numpy as np

from engine.acoustics.broadband.bands import band_index, third_octave_bands, tones_to_bands

#: IEC 61260-1 / ANSI S1.11 nominal one-third-octave mid-band frequencies, 20 Hz - 20 kHz.
NOMINAL_HZ = [20, 25, 31.5, 40, 50, 63, 80, 100, 125, 160, 200, 250, 315, 400, 500, 630, 800]
NOMINAL_HZ += [1000, 1250, 1600, 2000, 2500, 3150, 4000, 5000, 6300, 8000, 10000, 12500]
NOMINAL_HZ += [16000, 20000]
#: IEC 61672-1:2013 Table 3, A-weighting at those frequencies [dB] (rounded to 0.1 dB).
A_TABLE_DB = [-50.5, -44.7, -39.4, -34.6, -30.2, -26.2, -22.5, -19.1, -16.1, -13.4, -10.9]
A_TABLE_DB += [-8.6, -6.6, -4.8, -3.2, -1.9, -0.8, 0.0, 0.6, 1.0, 1.2, 1.3, 1.2, 1.0, 0.5]
A_TABLE_DB += [-0.1, -1.1, -2.5, -4.3, -6.6, -9.3]


def test_band_centres_and_edges_are_iec_61260_base_10() -> None:
    """IEC 61260-1 eq. 1-3 (base 10, G = 10^(3/10)): f_m = 1000 x 10^(x/10) Hz for
    x = -17..13, edges f_m x 10^(-+1/20), contiguous; nominal labels as the standard's table."""
    b = third_octave_bands()
    x = np.arange(-17, 14)
    exact = 1000.0 * 10.0 ** (x / 10.0)
    np.testing.assert_allclose(b.centre_hz, exact, rtol=1e-12)
    np.testing.assert_allclose(b.lower_hz, exact * 10 ** (-1 / 20), rtol=1e-12)
    np.testing.assert_allclose(b.upper_hz, exact * 10 ** (1 / 20), rtol=1e-12)
    np.testing.assert_allclose(b.upper_hz[:-1], b.lower_hz[1:], rtol=1e-12)
    np.testing.assert_array_equal(b.nominal_hz, NOMINAL_HZ)


def test_a_weighting_at_band_centres_matches_iec_61672_table() -> None:
    """IEC 61672-1 Table 3: A(f) at the exact mid-band frequencies rounds to the tabulated
    values (|difference| <= 0.05 dB, the table's rounding)."""
    b = third_octave_bands()
    assert np.max(np.abs(b.a_weighting_db - np.array(A_TABLE_DB))) <= 0.05 + 1e-9


def test_tones_fall_into_the_band_whose_edges_contain_them() -> None:
    """A tone at f belongs to the band with lower <= f < upper: a tone at a lower edge is in
    that band, one just below it in the band before; tones outside 20 Hz - 20 kHz bands are
    dropped; the band sums conserve the in-range energy."""
    b = third_octave_bands()
    f = np.array([b.lower_hz[5], b.lower_hz[5] * (1 - 1e-9), b.centre_hz[10], 5.0, 3e4])
    np.testing.assert_array_equal(band_index(f, b), [5, 4, 10, -1, -1])
    ms = np.array([[1.0, 2.0, 4.0, 8.0, 16.0]])
    bands = tones_to_bands(ms, f, b)
    assert bands.shape == (1, b.n_bands)
    assert bands[0, 5] == 1.0 and bands[0, 4] == 2.0 and bands[0, 10] == 4.0
    assert bands.sum() == 7.0
