"""Irregular seas: JONSWAP spectrum, sea states 0-8, cos-2s spreading, encounter frequency, and the wave
components that drive the vessel's heave, roll and pitch (``vessel.sea_model = "spectrum"``).

Model (docs/model/seas.md):

* Spectrum, eq. (S1): ``S(w) = Hs^2/16 * g(w/wp) / (wp G)``, ``g(x) = x^-5 exp(-5/4 x^-4) gamma^r(x)``,
  ``r = exp(-(x-1)^2 / (2 sigma^2))``, ``sigma = 0.07`` (x <= 1) / ``0.09``, ``G = int g dx``, so that
  ``m0 = int S dw = Hs^2/16`` exactly; ``gamma = 1`` is Pierson-Moskowitz (``G = 1/5``, the closed form
  ``5/16 Hs^2 wp^4 w^-5 exp(-5/4 (wp/w)^4)``). ``wp = 2 pi / Tp``, w in rad/s, S in m^2 s/rad.
* Sea states (``SEA_STATE_TABLE``): significant wave height and most probable modal (peak) period of the
  open-ocean North Atlantic table of Lee, Bales & Voelker (1981), adopted by NATO STANAG 4194.
* Components, eq. (S2): K equal-energy bins of S (edges at the quantiles k/K of S, the outer ones at
  1e-4 and 1 - 5e-4); one frequency per bin drawn from S restricted to the bin (stratified sampling:
  ``w_k = F^-1((k + u_k) / K)``, so the expected sampled spectrum is S itself, not its bin average) and
  one direction per component, drawn once per master seed (the scenario's lines); amplitude
  ``a = sqrt(2 m0 / K)``; per sample its own phase
  ``eps ~ U[0, 2 pi)``, direction ``beta_k = beta + delta_k`` with ``delta_k`` drawn from the cos-2s
  spreading ``D(delta) ~ cos^(2s)(delta/2)`` (s = 0: long-crested, ``delta = 0``). Random (not equally spaced)
  frequencies make the record aperiodic (no common period within any mission).
* Encounter frequency, eq. (S3): ``w_e = w + (w^2/g) U cos(beta)`` (deep water; 0 = head seas raises it).
* Response, eq. (S4): DOF j (heave m, roll rad, pitch rad) = ``Re sum_k H_j(|w_e,k|, beta_k) a e^{i(w_e,k t + eps_k)}``
  (H conjugated where ``w_e < 0``), its rate and acceleration the exact derivatives. The zero-speed RAO
  is read at the encounter frequency, the frequency the hull oscillates at (exact at U = 0, the default).

The closed loop integrates the vessel exactly as under Table 2: the heave, roll and pitch body
accelerations of eq. (5) are the known forcing ``Re sum_k (-w_e^2) C_jk z_k(t)``; Table 2's
``zeta_i sin(omega_i t + rho_i)`` is the one-component case of this forcing. The forcing is exact at
every RK4 stage and cheap: the scenario's spectral lines (frequencies, directions, operators) are drawn
once per master seed and shared by its samples, and each sample draws its own phases, so
``Re sum_k [D_jk e^{i w_e t}] e^{i eps_k}`` is a time-only factor computed once per step for the whole
batch times a per-sample phasor: one (B, 2K) x (2K, 9) matrix product per step, not a sine per
component per RK4 stage per sample.
"""

from __future__ import annotations

import functools
import math
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax import Array

from landing_jax.physics.rao import RAOTable
from landing_jax.physics.vec3 import Vec3

GRAVITY = 9.81  # m/s^2, deep-water dispersion w^2 = g k

# Sea state: (significant wave height Hs m, most probable modal period Tp s). Lee, Bales & Voelker (1981),
# "Standardized wave and wind environments for NATO operational areas", DTNSRDC/SPD-0919-01, open-ocean
# North Atlantic table (STANAG 4194). The table's row "0-1" gives Hs 0.05 m and no period: sea state 0 is
# calm (Hs = 0), sea state 1 takes Hs 0.05 m and sea state 2's 7.5 s (an assumption; docs/model/seas.md).
SEA_STATE_TABLE: dict[int, tuple[float, float]] = {
    0: (0.0, 7.5), 1: (0.05, 7.5), 2: (0.3, 7.5), 3: (0.88, 7.5), 4: (1.88, 8.8),
    5: (3.25, 9.7), 6: (5.0, 12.4), 7: (7.5, 15.0), 8: (11.5, 16.4),
}
# Ranges of the modal period in the same table (s), for reference (not used by the model).
SEA_STATE_PERIOD_RANGE: dict[int, tuple[float, float]] = {
    2: (3.3, 12.8), 3: (5.0, 14.8), 4: (6.1, 15.2), 5: (8.3, 15.5), 6: (9.8, 16.2), 7: (11.8, 18.5),
    8: (14.2, 18.6),
}
EDGE_QUANTILES = (1e-4, 1.0 - 5e-4)  # outer edges of the equal-energy bins


def sea_state_parameters(sea_state: int, hs: float = 0.0, tp: float = 0.0) -> tuple[float, float]:
    """``(Hs m, Tp s)`` of a sea state, an explicit positive ``hs`` / ``tp`` overriding the table."""
    if sea_state not in SEA_STATE_TABLE:
        raise ValueError(f"unknown sea state {sea_state}; known: 0..8")
    table_hs, table_tp = SEA_STATE_TABLE[sea_state]
    return (hs if hs > 0 else table_hs), (tp if tp > 0 else table_tp)


def _shape(x: np.ndarray, gamma: float) -> np.ndarray:
    """Unnormalised JONSWAP shape ``g(x)``, x = w / wp (eq. (S1))."""
    x = np.asarray(x, float)
    out = np.zeros_like(x)
    pos = x > 0
    xp = x[pos]
    sigma = np.where(xp <= 1.0, 0.07, 0.09)
    out[pos] = xp**-5 * np.exp(-1.25 * xp**-4) * gamma ** np.exp(-((xp - 1.0) ** 2) / (2 * sigma**2))
    return out


@functools.lru_cache(maxsize=32)
def _normalised_cdf(gamma: float) -> tuple[np.ndarray, np.ndarray, float]:
    """Grid x, CDF of g on it (0..1) and G = int_0^inf g dx (trapezoid on a fine grid + the x^-5 tail)."""
    x = np.concatenate([np.linspace(0.05, 3.0, 60001)[:-1], np.geomspace(3.0, 200.0, 40001)])
    g = _shape(x, gamma)
    cum = np.concatenate([[0.0], np.cumsum(0.5 * (g[1:] + g[:-1]) * np.diff(x))])
    tail = x[-1] ** -4 / 4.0  # gamma^r -> 1 and exp -> 1 far above the peak
    total = cum[-1] + tail
    return x, cum / total, float(total)


def jonswap(w: Any, hs: float, tp: float, gamma: float = 3.3) -> np.ndarray:
    """JONSWAP spectral density ``S(w)`` (m^2 s/rad) at w (rad/s), eq. (S1); gamma = 1: Pierson-Moskowitz."""
    wp = 2.0 * np.pi / tp
    _, _, total = _normalised_cdf(float(gamma))
    return hs**2 / 16.0 * _shape(np.asarray(w, float) / wp, gamma) / (wp * total)


def quantile_table(gamma: float, n: int = 4097) -> np.ndarray:
    """(n,) normalised frequencies w / wp at the energy levels ``linspace(q_lo, q_hi, n)`` of S
    (``EDGE_QUANTILES``): the inverse spectral CDF the components are drawn from (eq. (S2))."""
    x, cdf, _ = _normalised_cdf(float(gamma))
    return np.interp(np.linspace(EDGE_QUANTILES[0], EDGE_QUANTILES[1], n), cdf, x)


def bin_edges(components: int, gamma: float) -> np.ndarray:
    """(K+1,) edges of K equal-energy bins in normalised frequency w / wp (eq. (S2))."""
    x, cdf, _ = _normalised_cdf(float(gamma))
    q = np.linspace(EDGE_QUANTILES[0], EDGE_QUANTILES[1], components + 1)
    return np.interp(q, cdf, x)


def spreading_inverse_cdf(s: float, n: int = 257) -> np.ndarray:
    """(n,) direction offsets (rad) at the uniform levels ``linspace(0, 1, n)`` of the cos-2s spreading
    ``D(delta) ~ cos^(2s)(delta / 2)`` on (-pi, pi]; s = 0 means long-crested (all zeros)."""
    if s <= 0:
        return np.zeros(n)
    d = np.linspace(-np.pi, np.pi, 20001)
    dens = np.cos(d / 2.0) ** (2.0 * s)
    cdf = np.concatenate([[0.0], np.cumsum(0.5 * (dens[1:] + dens[:-1]) * np.diff(d))])
    cdf /= cdf[-1]
    return np.interp(np.linspace(0.0, 1.0, n), cdf, d)


class SeaParams(NamedTuple):
    """Array parameters of the spectral sea (shared by the samples of a scenario).

    amplitude: () component amplitude ``sqrt(2 m0 / K)``, m.   peak_frequency: () ``wp``, rad/s.
    quantiles: (Q,) inverse spectral CDF in w / wp (``quantile_table``).   heading: () mean wave heading ``beta``, rad.
    spread: (n,) inverse CDF of the spreading offset, rad.   forward_speed: () U, m/s.
    rao_frequency: (F,) rad/s.   rao_heading: (H+1,) rad (the first heading repeated + 2 pi).
    rao_re, rao_im: (F, H+1, 3) the complex RAO [heave m/m, roll rad/m, pitch rad/m].
    """

    amplitude: Array
    peak_frequency: Array
    quantiles: Array
    heading: Array
    spread: Array
    forward_speed: Array
    rao_frequency: Array
    rao_heading: Array
    rao_re: Array
    rao_im: Array


def sea_params(hs: float, tp: float, gamma: float, heading_deg: float, spreading_s: float, components: int,
               forward_speed: float, table: RAOTable, dtype) -> SeaParams:
    """Build ``SeaParams`` (arrays of ``dtype``) from the sea description and an RAO table."""
    a = lambda x: jnp.asarray(np.asarray(x, np.float64), dtype)  # noqa: E731
    m0 = hs**2 / 16.0
    c = table.amplitude * np.exp(1j * table.phase_rad)
    c = np.concatenate([c, c[:, :1]], axis=1)
    heads = np.radians(np.append(table.heading_deg, table.heading_deg[0] + 360.0))
    return SeaParams(
        amplitude=a(math.sqrt(2.0 * m0 / components)), peak_frequency=a(2.0 * np.pi / tp),
        quantiles=a(quantile_table(gamma)), heading=a(math.radians(heading_deg)),
        spread=a(spreading_inverse_cdf(spreading_s)), forward_speed=a(forward_speed),
        rao_frequency=a(table.frequency_radps), rao_heading=a(heads), rao_re=a(c.real), rao_im=a(c.imag),
    )


def interpolate_rao_jax(sea: SeaParams, frequency: Array, heading: Array) -> tuple[Array, Array]:
    """The complex RAO at (K,) frequencies (rad/s) and (K,) headings (rad): ``(re, im)``, (3, K) each.

    Same rule as ``rao.interpolate_rao``: bilinear in real and imaginary parts, held below the lowest
    frequency, zero above the highest, periodic in heading.
    """
    fr, hd = sea.rao_frequency, sea.rao_heading
    two_pi = 2.0 * np.pi
    h = jnp.mod(heading, two_pi)
    h = jnp.where(h < hd[0], h + two_pi, h)
    j = jnp.clip(jnp.searchsorted(hd, h, side="right") - 1, 0, hd.shape[0] - 2)
    u = (h - hd[j]) / (hd[j + 1] - hd[j])
    fq = jnp.clip(frequency, fr[0], fr[-1])
    i = jnp.clip(jnp.searchsorted(fr, fq, side="right") - 1, 0, fr.shape[0] - 2)
    v = (fq - fr[i]) / (fr[i + 1] - fr[i])
    inside = frequency <= fr[-1]

    def bilinear(t):  # t (F, H+1, 3) -> (3, K)
        val = ((1 - v)[:, None] * ((1 - u)[:, None] * t[i, j] + u[:, None] * t[i, j + 1])
               + v[:, None] * ((1 - u)[:, None] * t[i + 1, j] + u[:, None] * t[i + 1, j + 1]))
        return jnp.where(inside[:, None], val, 0.0).T

    return bilinear(sea.rao_re), bilinear(sea.rao_im)


class Lines(NamedTuple):
    """The spectral lines of a scenario's sea, shared by its samples (K,) each (eq. (S2)-(S4)).

    frequency: w, rad/s.   encounter: w_e, rad/s (signed).   direction: beta_k, rad.   amplitude: () a, m.
    coef_re, coef_im: (3, K) ``C_jk = H_j a``: DOF j's complex amplitude [heave m, roll rad, pitch rad].
    acc_re, acc_im: (3, K) ``D_jk = -w_e,k^2 C_jk``, the body accelerations' [m/s^2, rad/s^2, rad/s^2].
    """

    frequency: Array
    encounter: Array
    direction: Array
    amplitude: Array
    coef_re: Array
    coef_im: Array
    acc_re: Array
    acc_im: Array


class Components(NamedTuple):
    """One sample's wave components: the scenario's lines and the sample's phases (K,) each.

    frequency, encounter, direction, amplitude, coef_re, coef_im as in ``Lines``; phase: eps_k, rad.
    """

    frequency: Array
    encounter: Array
    phase: Array
    direction: Array
    amplitude: Array
    coef_re: Array
    coef_im: Array


def draw_lines(sea: SeaParams, key: Array, components: int) -> Lines:
    """The spectral lines (frequencies, directions, responses) from ``key`` (eq. (S2)-(S4)); float32 draws."""
    dtype = sea.amplitude.dtype
    u = jax.random.uniform(key, (2, components), jnp.float32).astype(dtype)
    q = (jnp.arange(components, dtype=dtype) + u[0]) / components  # stratified energy levels, eq. (S2)
    w = sea.peak_frequency * jnp.interp(q, jnp.linspace(0.0, 1.0, sea.quantiles.shape[0], dtype=dtype),
                                        sea.quantiles)
    levels = jnp.linspace(0.0, 1.0, sea.spread.shape[0], dtype=dtype)
    beta = sea.heading + jnp.interp(u[1], levels, sea.spread)
    w_e = w + w**2 / GRAVITY * sea.forward_speed * jnp.cos(beta)  # eq. (S3)
    re, im = interpolate_rao_jax(sea, jnp.abs(w_e), beta)
    im = jnp.where(w_e < 0, -im, im)  # a negative encounter frequency sees the conjugate response
    c_re, c_im = sea.amplitude * re, sea.amplitude * im
    return Lines(w, w_e, beta, sea.amplitude, c_re, c_im, -(w_e**2) * c_re, -(w_e**2) * c_im)


def draw_phases(key: Array, components: int, dtype) -> Array:
    """A sample's component phases ``eps_k ~ U[0, 2 pi)`` (K,), rad (float32 draw, then cast)."""
    return (2.0 * np.pi * jax.random.uniform(key, (components,), jnp.float32)).astype(dtype)


def components_of(lines: Lines, phase: Array) -> Components:
    """A sample's ``Components`` from the lines and its phases."""
    return Components(lines.frequency, lines.encounter, phase, lines.direction, lines.amplitude, lines.coef_re,
                      lines.coef_im)


def draw_components(sea: SeaParams, key: Array, components: int) -> Components:
    """Lines and phases from one key (tests and figures; the engine draws the lines once per seed)."""
    lines = draw_lines(sea, jax.random.fold_in(key, 1), components)
    return components_of(lines, draw_phases(jax.random.fold_in(key, 2), components, sea.amplitude.dtype))


class SpectralForcing(NamedTuple):
    """The forcing over one step ``[t0, t0 + dt]`` at the RK4 nodes t0, t0 + dt/2, t0 + dt (``Vec3`` each)."""

    t0: Array
    dt: Array
    accel0: Vec3
    accel_half: Vec3
    accel1: Vec3


def phasor(phase: Array) -> Array:
    """A sample's phasors ``[cos eps, sin eps]`` (2K,), concatenated once per sample (not per step)."""
    return jnp.concatenate([jnp.cos(phase), jnp.sin(phase)])


def step_forcing(lines: Lines, phasors: Array, t0: Array, dt: Array) -> SpectralForcing:
    """The exact forcing ``Re sum_k D_jk e^{i (w_e,k t + eps_k)}`` at the step's three RK4 nodes.

    Split as ``Re sum_k [D_jk e^{i w_e,k t}] e^{i eps_k}``: the bracket depends on time only and is
    computed once per step for the whole batch (``t0`` and ``lines`` are not batched: 3 K sines and
    cosines); each sample then takes one small matrix product with its phasors (``phasor``, (2K,)),
    which ``vmap`` turns into a (B, 2K) x (2K, 9) matrix product (45 ns per sample-step at B = 1024; a
    concatenation of the phasors inside the step tripled that).
    """
    times = t0 + dt * jnp.asarray([0.0, 0.5, 1.0], t0.dtype)  # (3,)
    arg = times[:, None] * lines.encounter[None, :]  # (3, K)
    c, s = jnp.cos(arg), jnp.sin(arg)
    g_re = lines.acc_re[None] * c[:, None] - lines.acc_im[None] * s[:, None]  # (3 nodes, 3 DOF, K)
    g_im = lines.acc_re[None] * s[:, None] + lines.acc_im[None] * c[:, None]
    basis = jnp.concatenate([g_re, -g_im], axis=-1).reshape(9, -1)  # (9, 2K)
    acc = basis @ phasors  # (9,); under vmap (B, 9)
    # each value through a two-element reduction with a runtime zero (closed_loop.materialize): a
    # contiguous (B,) array, so the vector field's fused loops do not read strided columns of (B, 9)
    false = lines.amplitude != lines.amplitude
    acc = [jnp.sum(jnp.stack([acc[k], false.astype(acc.dtype)]), axis=0) for k in range(9)]
    node = [Vec3(acc[3 * n], acc[3 * n + 1], acc[3 * n + 2]) for n in range(3)]
    return SpectralForcing(t0, dt, *node)


def evaluate(forcing: SpectralForcing, t: Array) -> Vec3:
    """The forcing at a stage time ``t``: the quadratic through the three nodes, so exact at every RK4
    stage (s = (t - t0) / dt in {0, 1/2, 1})."""
    s = (t - forcing.t0) / forcing.dt
    l0, l_half, l1 = (2 * s - 1) * (s - 1), 4 * s * (1 - s), s * (2 * s - 1)
    return forcing.accel0 * l0 + forcing.accel_half * l_half + forcing.accel1 * l1


def elevation_at(lines: Lines, phase: Array, t: Array) -> Array:
    """Wave elevation at the reference point (m) at times t (N,), in the lines' dtype (JAX)."""
    return jnp.sum(lines.amplitude * jnp.cos(t[:, None] * lines.encounter[None, :] + phase[None, :]), axis=-1)


def motion_offsets(comp: Components) -> tuple[Array, Array]:
    """Displacement (3,) [heave m, roll rad, pitch rad] and rate (3,) of the prescribed motion at t = 0
    (eq. (S4)): the initial offsets that put the integrated vessel on the component sum."""
    disp = jnp.sum(comp.coef_re * jnp.cos(comp.phase) - comp.coef_im * jnp.sin(comp.phase), axis=-1)
    rate = -jnp.sum(comp.encounter * (comp.coef_re * jnp.sin(comp.phase) + comp.coef_im * jnp.cos(comp.phase)),
                    axis=-1)
    return disp, rate


# --- NumPy evaluation of a record (figures, records and tests) ---------------------------------------

def numpy_components(comp: Components) -> Components:
    """``comp`` as float64 NumPy arrays."""
    return Components(*(np.asarray(x, np.float64) for x in comp))


def elevation(comp: Components, t: np.ndarray) -> np.ndarray:
    """Wave elevation at the reference point (m) at times t (N,): ``sum_k a cos(w_e t + eps)``."""
    comp = numpy_components(comp)
    arg = np.asarray(t, float)[:, None] * comp.encounter[None, :] + comp.phase[None, :]
    return (comp.amplitude * np.cos(arg)).sum(-1)


def response(comp: Components, t: np.ndarray, derivative: int = 0) -> np.ndarray:
    """(N, 3) [heave m, roll rad, pitch rad] of the prescribed motion (eq. (S4)) or its derivatives."""
    comp = numpy_components(comp)
    c = comp.coef_re + 1j * comp.coef_im  # (3, K)
    z = np.exp(1j * (np.asarray(t, float)[:, None] * comp.encounter[None, :] + comp.phase[None, :]))  # (N, K)
    return np.real((z * (1j * comp.encounter[None, :]) ** derivative) @ c.T)
