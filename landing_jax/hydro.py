"""Hydrodynamics of the default vessel: a box hull solved with Capytaine (the optional ``[hydro]`` extra).

This regenerates ``landing_jax/data/box_hull_rao.npz`` (``landing-jax rao``); the simulator
itself only reads the committed table (``physics/rao.py``). Model (the page "Response operators",
docs/model/rao.md):

* Hull: a rectangular box, length ``L`` 20 m, beam ``B`` 6 m, draught ``T`` 1.5 m (a small work boat or
  patrol craft with a drone pad on its deck), deep water, sea water ``rho`` 1025 kg/m^3, ``g`` 9.81.
  Mass = displaced mass ``rho L B T`` (free floating), centre of gravity on the centreline and
  midships at ``KG`` = 2.0 m above the keel (0.5 m above the waterline), radii of gyration about the CoG
  ``kxx = 0.38 B``, ``kyy = 0.25 L``, ``kzz = 0.26 L`` (usual ship values: roll 0.35-0.40 B, pitch and yaw
  about 0.25 L).
* Hydrostatics: Capytaine's hydrostatic stiffness of the same hull mesh with 2x2 Gauss-Legendre
  quadrature per panel, exact for a box (``C33 = rho g L B``, ``C44 = rho g V GM_T``,
  ``C55 = rho g V GM_L`` with ``GM = KB + BM - KG``, ``BM_T = B^2 / (12 T)``, ``BM_L = L^2 / (12 T)``).
* Hydrodynamics: Capytaine's linear potential-flow boundary-element solution (radiation of the six
  rigid-body modes about the CoG and diffraction), zero forward speed, an interior lid at
  ``z = -0.05 T`` against irregular frequencies, quadrilateral panels of about ``panel_m`` (all sides).
* Equation of motion (e^{-i omega t} in Capytaine):
  ``[-omega^2 (M + A(omega)) - i omega (B(omega) + B_visc) + C] X = F_exc`` for all six DOFs coupled
  (``capytaine.post_pro.rao``). ``B_visc`` is a linear viscous roll damping, a fraction ``zeta`` (default
  0.08) of the critical roll damping ``2 sqrt(C44 (I44 + A44(omega_4)))`` at the natural roll frequency
  ``omega_4 = sqrt(C44 / (I44 + A44(omega_4)))``: potential flow gives only the wave-making part of roll
  damping, while friction and bilge eddies dominate for a sharp-bilged hull (Himeno 1981; ITTC
  recommended procedure 7.5-02-07-04.5, 2011). The other DOFs are damped by radiation only.
* Conventions: Capytaine's and the simulator's body frames coincide (x forward, y to port, z up, roll
  and pitch right-handed about x and y). Capytaine's incident wave has elevation
  ``Re{e^{i(k(x cos b + y sin b) - omega t)}}`` (``b`` = the direction the waves travel TO, from +x):
  heading ``h`` (waves coming FROM, 0 = head seas) is ``b = 180 deg - h``. Its motion ``Re{X e^{-i omega t}}``
  is ``Re{conj(X) e^{+i omega t}}``: the table's complex operator is ``conj(X)``.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from landing_jax.physics.rao import RAO_DOFS, RAOTable, from_complex

HYDRO_EXTRA = "hydro"
CAPYTAINE_DOFS = ("Surge", "Sway", "Heave", "Roll", "Pitch", "Yaw")
# Table DOFs within Capytaine's six rigid-body DOFs.
TABLE_DOF_INDEX = tuple(CAPYTAINE_DOFS.index(d.capitalize()) for d in RAO_DOFS)
DEFAULT_FREQUENCIES_RADPS = np.round(np.arange(0.20, 2.5001, 0.05), 10)  # 47 frequencies
DEFAULT_HEADINGS_DEG = np.arange(0.0, 360.0, 15.0)  # 24 headings
DEFAULT_PANEL_M = 0.5  # the committed table (convergence: benchmarks/test_rao_convergence.py)


class HydroUnavailable(RuntimeError):
    """Capytaine (the ``[hydro]`` extra) is not installed."""


def require_capytaine():
    """Import Capytaine or raise :class:`HydroUnavailable` with a one-line message naming the extra."""
    try:
        import capytaine
    except ImportError:
        raise HydroUnavailable(f"the RAO computation needs Capytaine, the [{HYDRO_EXTRA}] extra: "
                               f"pip install 'landing-jax[{HYDRO_EXTRA}]'") from None
    return capytaine


@dataclass(frozen=True)
class BoxHull:
    """A box hull and its mass distribution (SI units; body frame x forward, y to port, z up, origin at
    the CoG's horizontal position on the waterline)."""

    length_m: float = 20.0
    beam_m: float = 6.0
    draft_m: float = 1.5
    kg_m: float = 2.0  # CoG height above the keel
    kxx_over_beam: float = 0.38
    kyy_over_length: float = 0.25
    kzz_over_length: float = 0.26
    roll_damping_ratio: float = 0.08  # viscous roll damping, fraction of critical
    rho_kgpm3: float = 1025.0
    g_mps2: float = 9.81

    @property
    def volume_m3(self) -> float:
        return self.length_m * self.beam_m * self.draft_m

    @property
    def mass_kg(self) -> float:
        return self.rho_kgpm3 * self.volume_m3

    @property
    def cog_z_m(self) -> float:
        """CoG height above the waterline (z = 0), m."""
        return self.kg_m - self.draft_m

    @property
    def gm_t_m(self) -> float:
        """Transverse metacentric height ``KB + BM_T - KG``, m."""
        return self.draft_m / 2 + self.beam_m**2 / (12 * self.draft_m) - self.kg_m

    @property
    def gm_l_m(self) -> float:
        """Longitudinal metacentric height ``KB + BM_L - KG``, m."""
        return self.draft_m / 2 + self.length_m**2 / (12 * self.draft_m) - self.kg_m

    @property
    def radii_of_gyration_m(self) -> tuple[float, float, float]:
        return (self.kxx_over_beam * self.beam_m, self.kyy_over_length * self.length_m,
                self.kzz_over_length * self.length_m)

    def dry_roll_frequency_radps(self) -> float:
        """``sqrt(g GM_T) / kxx`` (no added inertia), rad/s."""
        return math.sqrt(self.g_mps2 * self.gm_t_m) / self.radii_of_gyration_m[0]

    def inertia_diagonal(self) -> np.ndarray:
        """(6,) rigid-body inertia about the CoG: kg (x3), kg m^2 (x3)."""
        m = self.mass_kg
        kxx, kyy, kzz = self.radii_of_gyration_m
        return np.array([m, m, m, m * kxx**2, m * kyy**2, m * kzz**2])

    def describe(self) -> str:
        kxx, kyy, kzz = self.radii_of_gyration_m
        return (f"box hull L={self.length_m:g} m B={self.beam_m:g} m T={self.draft_m:g} m, mass {self.mass_kg:.0f} kg, "
                f"KG={self.kg_m:g} m, GM_T={self.gm_t_m:.3f} m, GM_L={self.gm_l_m:.2f} m, kxx={kxx:.2f} kyy={kyy:.2f} "
                f"kzz={kzz:.2f} m, viscous roll damping {100 * self.roll_damping_ratio:g}% of critical")


def box_body(hull: BoxHull, panel_m: float, quadrature: str | None = None):
    """The wetted box as a Capytaine ``FloatingBody`` with six rigid-body DOFs about the CoG and an
    interior lid at ``z = -0.05 T``; panels of at most ``panel_m`` along each side."""
    cpt = require_capytaine()
    size = (hull.length_m, hull.beam_m, hull.draft_m)
    resolution = tuple(max(1, math.ceil(s / panel_m - 1e-9)) for s in size)
    mesh = cpt.mesh_parallelepiped(size=size, center=(0.0, 0.0, -hull.draft_m / 2), resolution=resolution,
                                   missing_sides={"top"}, name=f"box_{panel_m:g}m")
    lid = mesh.generate_lid(z=-0.05 * hull.draft_m)
    if quadrature is not None:
        mesh = mesh.with_quadrature(quadrature)
    cog = (0.0, 0.0, hull.cog_z_m)
    return cpt.FloatingBody(mesh=mesh, lid_mesh=lid, dofs=cpt.rigid_body_dofs(rotation_center=cog),
                            center_of_mass=cog, mass=hull.mass_kg, name=f"box_{panel_m:g}m")


def _dof_matrix(values: np.ndarray, name: str):
    import xarray as xr

    return xr.DataArray(np.asarray(values, dtype=float), dims=["influenced_dof", "radiating_dof"],
                        coords={"influenced_dof": list(CAPYTAINE_DOFS), "radiating_dof": list(CAPYTAINE_DOFS)},
                        name=name)


def hydrostatic_stiffness(hull: BoxHull, panel_m: float) -> np.ndarray:
    """(6, 6) hydrostatic stiffness about the CoG (Capytaine, Gauss-Legendre 2 quadrature), N/m, N, N m."""
    body = box_body(hull, panel_m, quadrature="Gauss-Legendre 2")
    stiffness = body.compute_hydrostatic_stiffness(rho=hull.rho_kgpm3, g=hull.g_mps2)
    return np.asarray(stiffness.sel(influenced_dof=list(CAPYTAINE_DOFS), radiating_dof=list(CAPYTAINE_DOFS)).values)


def _solve(body, hull: BoxHull, omegas, betas, radiating_dofs):
    cpt = require_capytaine()
    import xarray as xr

    coords = {"omega": np.atleast_1d(np.asarray(omegas, dtype=float)), "radiating_dof": list(radiating_dofs),
              "water_depth": [np.inf], "rho": [hull.rho_kgpm3], "g": [hull.g_mps2]}
    if betas is not None:
        coords["wave_direction"] = np.atleast_1d(np.asarray(betas, dtype=float))
    solver = cpt.BEMSolver()
    return solver.fill_dataset(xr.Dataset(coords=coords), body, progress_bar=False, hydrostatics=False)


def natural_roll_frequency(hull: BoxHull, body, c44: float, tol_radps: float = 1e-4,
                           max_iterations: int = 8) -> tuple[float, float]:
    """``omega_4 = sqrt(C44 / (I44 + A44(omega_4)))`` by fixed-point iteration (a roll radiation solve per
    step, until the step is below ``tol_radps``), starting from the dry frequency ``sqrt(C44 / I44)``.
    Returns ``(omega_4 rad/s, A44(omega_4) kg m^2)``."""
    i44 = hull.inertia_diagonal()[3]
    omega, a44 = math.sqrt(c44 / i44), 0.0
    for _ in range(max_iterations):
        ds = _solve(body, hull, [omega], None, ["Roll"])
        a44 = float(ds["added_mass"].sel(radiating_dof="Roll", influenced_dof="Roll").values.squeeze())
        omega, previous = math.sqrt(c44 / (i44 + a44)), omega
        if abs(omega - previous) < tol_radps:
            break
    return omega, a44


def heading_to_capytaine(heading_deg) -> np.ndarray:
    """Capytaine's ``wave_direction`` (rad, direction of travel from +x) of the table's heading (deg,
    direction the waves come from, 0 = head seas): ``180 deg - heading`` modulo 360."""
    return np.radians(np.mod(180.0 - np.asarray(heading_deg, dtype=float), 360.0))


def compute_rao(hull: BoxHull = BoxHull(), frequencies_radps=DEFAULT_FREQUENCIES_RADPS,
                headings_deg=DEFAULT_HEADINGS_DEG, panel_m: float = DEFAULT_PANEL_M) -> tuple[RAOTable, dict]:
    """Solve the box hull's heave, roll and pitch operators (coupled six-DOF equation of motion).

    Args:
        frequencies_radps: (F,) wave frequencies, rad/s, increasing.
        headings_deg: (H,) headings, deg, increasing in [0, 360) (0 = head seas, 90 = beam seas from starboard).
        panel_m: largest panel side, m.

    Returns:
        table: the :class:`RAOTable` in the simulator's conventions (``physics/rao.py``).
        info: diagnostics (hull, panels, hydrostatics against the box formulas, natural roll frequency,
            viscous roll damping).
    """
    cpt = require_capytaine()
    freqs = np.asarray(frequencies_radps, dtype=float)
    heads = np.asarray(headings_deg, dtype=float)
    body = box_body(hull, panel_m)
    # Capytaine's incident wave elevation at the origin is 1 + 0i (the phase reference of the table).
    probe = cpt.DiffractionProblem(body=body, omega=1.0, wave_direction=0.0, rho=hull.rho_kgpm3, g=hull.g_mps2)
    from capytaine.bem.airy_waves import airy_waves_free_surface_elevation

    eta0 = complex(np.asarray(airy_waves_free_surface_elevation(np.zeros((1, 2)), probe)).ravel()[0])
    if abs(eta0 - 1.0) > 1e-12:
        raise RuntimeError(f"unexpected Capytaine incident-wave phase at the origin: {eta0}")

    stiffness = hydrostatic_stiffness(hull, panel_m)
    omega4, a44 = natural_roll_frequency(hull, body, stiffness[3, 3])
    i44 = hull.inertia_diagonal()[3]
    b44_visc = hull.roll_damping_ratio * 2.0 * math.sqrt(stiffness[3, 3] * (i44 + a44))
    dissipation = np.zeros((6, 6))
    dissipation[3, 3] = b44_visc

    betas = heading_to_capytaine(heads)
    ds = _solve(body, hull, freqs, betas, CAPYTAINE_DOFS)
    ds["inertia_matrix"] = _dof_matrix(np.diag(hull.inertia_diagonal()), "inertia_matrix")
    ds["hydrostatic_stiffness"] = _dof_matrix(stiffness, "hydrostatic_stiffness")
    motion = cpt.post_pro.rao(ds, dissipation=_dof_matrix(dissipation, "dissipation"))
    motion = motion.squeeze(drop=True).sel(radiating_dof=list(CAPYTAINE_DOFS))
    motion = motion.transpose("omega", "wave_direction", "radiating_dof")
    x = np.asarray(motion.values)  # (F, H, 6), e^{-i omega t}, rows in the order of betas (selected below)
    x = x[:, [int(np.argmin(np.abs(np.asarray(motion.wave_direction) - b))) for b in betas], :]
    table_rao = np.conj(x[:, :, list(TABLE_DOF_INDEX)])  # e^{+i omega t}

    analytic = {"C33": hull.rho_kgpm3 * hull.g_mps2 * hull.length_m * hull.beam_m,
                "C44": hull.rho_kgpm3 * hull.g_mps2 * hull.volume_m3 * hull.gm_t_m,
                "C55": hull.rho_kgpm3 * hull.g_mps2 * hull.volume_m3 * hull.gm_l_m}
    nb_panels = int(body.mesh.nb_faces)
    nb_lid = int(body.lid_mesh.nb_faces)
    name = (f"{hull.describe()}; Capytaine {cpt.__version__} BEM, deep water, zero speed, {nb_panels} hull panels "
            f"(<= {panel_m:g} m) + {nb_lid} lid panels, coupled 6-DOF about the CoG, natural roll frequency "
            f"{omega4:.3f} rad/s, B44_visc={b44_visc:.4g} N m s; landing_jax/hydro.py")
    info = {"hull": asdict(hull), "panel_m": panel_m, "hull_panels": nb_panels, "lid_panels": nb_lid,
            "stiffness_capytaine": {"C33": stiffness[2, 2], "C44": stiffness[3, 3], "C55": stiffness[4, 4]},
            "stiffness_box_formula": analytic, "natural_roll_frequency_radps": omega4,
            "dry_roll_frequency_radps": hull.dry_roll_frequency_radps(), "a44_kgm2": a44, "b44_visc_Nms": b44_visc,
            "capytaine_version": cpt.__version__}
    return from_complex(freqs, heads, table_rao, name), info


def write_rao_table(out, panel_m: float = DEFAULT_PANEL_M, roll_damping_ratio: float = 0.08,
                    echo=print) -> tuple[RAOTable, dict]:
    """Solve the default box hull (``BoxHull`` with ``roll_damping_ratio``) on the default frequency and
    heading grid and write the table to ``out`` (``.npz`` or ``.csv``). Raises ``ValueError`` on bad
    arguments, :class:`HydroUnavailable` without Capytaine."""
    from pathlib import Path

    from landing_jax.physics.rao import save_rao

    if not panel_m > 0.0:
        raise ValueError(f"--panel must be positive, got {panel_m}")
    if not 0.0 <= roll_damping_ratio < 1.0:
        raise ValueError(f"--roll-damping must be in [0, 1), got {roll_damping_ratio}")
    if Path(out).suffix.lower() not in (".npz", ".csv"):
        raise ValueError(f"--out must end in .npz or .csv, got {out}")
    if not Path(out).resolve().parent.is_dir():
        raise ValueError(f"--out: directory {Path(out).parent} does not exist")
    cpt = require_capytaine()
    cpt.set_logging("WARNING")
    import time

    start = time.perf_counter()
    table, info = compute_rao(BoxHull(roll_damping_ratio=roll_damping_ratio), panel_m=panel_m)
    extra = {} if Path(out).suffix.lower() == ".csv" else {
        "natural_roll_frequency_radps": info["natural_roll_frequency_radps"], "a44_kgm2": info["a44_kgm2"],
        "b44_visc_Nms": info["b44_visc_Nms"], "panel_m": panel_m, "hull_panels": info["hull_panels"]}
    save_rao(table, out, extra)
    echo(f"{table.name}")
    echo(f"natural roll frequency {info['natural_roll_frequency_radps']:.3f} rad/s "
         f"(dry {info['dry_roll_frequency_radps']:.3f}); hydrostatics C33/C44/C55 against the box formulas: "
         + ", ".join(f"{info['stiffness_capytaine'][k] / info['stiffness_box_formula'][k]:.6f}"
                     for k in ("C33", "C44", "C55")))
    echo(f"wrote {out} ({table.frequency_radps.size} frequencies x {table.heading_deg.size} headings) "
         f"in {time.perf_counter() - start:.0f} s")
    return table, info
