"""Exact phase superposition of per-rotor spectra (conventions file, paper eq. 1-2).

An advance Delta Psi_i turns rotor i's pressure p_i(t) into p_i(t + Delta Psi_i / Omega), so
its n-th shaft harmonic is multiplied by exp(+i n Delta Psi_i), for either rotation direction:

    P_n(x) = sum_i P_{i,n}(x) exp(i n Delta Psi_i).

Computed once per case, the per-rotor spectra give the field of any phase vector — and of a
whole batch of candidates at once — for the cost of this sum.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..typing import ArrayLike, BoolArray, ComplexArray, FloatArray, IntArray

_BATCH_ELEMENTS = 4_000_000


@dataclass(frozen=True, eq=False)
class RotorSpectra:
    """Per-rotor complex shaft-harmonic spectra at a set of observers.

    Parameters
    ----------
    spectra : (n_rotors, n_obs, n_h) complex amplitudes P_{i,n} [Pa] for Delta Psi = 0.
    harmonics : (n_h,) shaft-harmonic numbers n.
    omega_rad_s : common shaft speed [rad/s].
    observers_m : (n_obs, 3) observer positions [m].
    n_blades : common blade count B (phase period 2*pi/B).
    """

    spectra: np.ndarray
    harmonics: np.ndarray
    omega_rad_s: float
    observers_m: np.ndarray
    n_blades: int

    def __post_init__(self) -> None:
        s = np.asarray(self.spectra, dtype=complex)
        h = np.asarray(self.harmonics, dtype=int)
        obs = np.asarray(self.observers_m, dtype=float)
        if s.ndim != 3 or s.shape[2] != h.size or s.shape[1] != obs.shape[0]:
            raise ValueError(
                f"spectra shape {s.shape} does not match harmonics ({h.size}) "
                f"and observers ({obs.shape[0]})"
            )
        object.__setattr__(self, "spectra", s)
        object.__setattr__(self, "harmonics", h)
        object.__setattr__(self, "observers_m", obs)

    @property
    def n_rotors(self) -> int:
        return int(self.spectra.shape[0])

    @property
    def n_observers(self) -> int:
        return int(self.spectra.shape[1])

    @property
    def frequencies_hz(self) -> FloatArray:
        out: FloatArray = self.harmonics * self.omega_rad_s / (2 * np.pi)
        return out

    def select(self, mask: BoolArray | IntArray) -> RotorSpectra:
        """The same spectra restricted to the observers selected by ``mask``."""
        return RotorSpectra(
            self.spectra[:, mask],
            self.harmonics,
            self.omega_rad_s,
            self.observers_m[mask],
            self.n_blades,
        )

    def _phase_factors(self, phases_rad: ArrayLike) -> ComplexArray:
        ph = self._check_phases(np.asarray(phases_rad, dtype=float))
        out: ComplexArray = np.exp(1j * ph[..., :, None] * self.harmonics)  # (..., n_rot, n_h)
        return out

    def _check_phases(self, ph: np.ndarray) -> np.ndarray:
        if ph.ndim == 0 or ph.shape[-1] != self.n_rotors:
            raise ValueError(
                f"phase vector has {ph.shape[-1] if ph.ndim else 1} entries, expected "
                f"{self.n_rotors} (one per rotor)"
            )
        if not np.all(np.isfinite(ph)):
            raise ValueError("phase vector contains NaN or inf")
        return ph

    def synchronized(self, phases_rad: ArrayLike) -> ComplexArray:
        """Total complex spectra for phase vector(s): (..., n_rot) -> (..., n_obs, n_h)."""
        fac = self._phase_factors(phases_rad)
        out: ComplexArray = np.einsum("...ih,ioh->...oh", fac, self.spectra)
        return out

    def harmonic_mean_square_pa2(
        self, phases_rad: ArrayLike, jitter_rad: float = 0.0
    ) -> FloatArray:
        """Mean-square pressure per harmonic, 2|P_n|^2: (..., n_rot) -> (..., n_obs, n_h).

        ``jitter_rad`` = sigma gives the expectation when every rotor's phase carries an
        independent Gaussian error N(0, sigma^2): cross terms i != j are multiplied by
        exp(-n^2 sigma^2), i.e. E = w |sum|^2 + (1 - w) sum |P_i|^2 with w = exp(-n^2 sigma^2).
        """
        total = self.synchronized(phases_rad)
        ms = 2.0 * (total.real**2 + total.imag**2)
        if jitter_rad:
            w = np.exp(-((self.harmonics * float(jitter_rad)) ** 2))
            ms = w * ms + (1 - w) * self.unsynchronized_harmonic_mean_square_pa2()
        return ms

    def mean_square_pa2(self, phases_rad: ArrayLike, jitter_rad: float = 0.0) -> FloatArray:
        """Tonal mean-square pressure over all harmonics: (..., n_rot) -> (..., n_obs) [Pa^2].

        Written as a real quadratic form so that a batch of candidates is one matrix product:
        ms = sum_n 2 sum_i |P_i|^2 + 4 sum_n sum_{i<j} w_n Re(exp(i n (D_i - D_j)) P_i P_j*),
        with w_n = exp(-n^2 sigma^2) for phase jitter sigma (w_n = 1 without).
        """
        ph = np.asarray(phases_rad, dtype=float)
        self._check_phases(ph)
        flat = ph.reshape(-1, self.n_rotors)
        weights = self._quadratic_form(float(jitter_rad))
        i, j = np.triu_indices(self.n_rotors, 1)
        out = np.empty((flat.shape[0], self.n_observers))
        step = max(1, _BATCH_ELEMENTS // max(1, weights.shape[0]))
        for a in range(0, flat.shape[0], step):
            diff = flat[a : a + step, i] - flat[a : a + step, j]  # (k, n_pairs)
            arg = self.harmonics[None, :, None] * diff[:, None, :]  # (k, n_h, n_pairs)
            feats = np.concatenate(
                [
                    np.cos(arg).reshape(len(diff), -1),
                    np.sin(arg).reshape(len(diff), -1),
                    np.ones((len(diff), 1)),
                ],
                axis=1,
            )
            out[a : a + step] = feats @ weights
        return out.reshape(ph.shape[:-1] + (self.n_observers,))

    def _quadratic_form(self, jitter_rad: float) -> FloatArray:
        """Rows (cos terms, sin terms, constant) x observers of :meth:`mean_square_pa2`."""
        cache = self.__dict__.setdefault("_forms", {})
        if jitter_rad not in cache:
            i, j = np.triu_indices(self.n_rotors, 1)
            gram = self.spectra[i] * np.conj(self.spectra[j])  # (n_pairs, n_obs, n_h)
            w = np.exp(-((self.harmonics * jitter_rad) ** 2))
            gram = (4.0 * w)[:, None, None] * gram.transpose(2, 0, 1)  # (n_h, n_pairs, n_obs)
            n_obs = self.n_observers
            cache.clear()
            cache[jitter_rad] = np.concatenate(
                [
                    gram.real.reshape(-1, n_obs),
                    -gram.imag.reshape(-1, n_obs),
                    self.unsynchronized_mean_square_pa2()[None],
                ],
                axis=0,
            )
        form: FloatArray = cache[jitter_rad]
        return form

    def unsynchronized_harmonic_mean_square_pa2(self) -> FloatArray:
        """Energy sum over rotors (random phases, paper 2.1.3): (n_obs, n_h) [Pa^2]."""
        out: FloatArray = 2.0 * (np.abs(self.spectra) ** 2).sum(axis=0)
        return out

    def unsynchronized_mean_square_pa2(self) -> FloatArray:
        """Tonal mean-square pressure of the unsynchronised reference: (n_obs,) [Pa^2]."""
        out: FloatArray = self.unsynchronized_harmonic_mean_square_pa2().sum(-1)
        return out
