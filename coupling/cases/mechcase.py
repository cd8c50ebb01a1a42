"""Mechanics case files: geometry, Table 1 materials, the activation law, the run.

Same rules as chemistry cases (coupling/cases/case.py): units on every dimensional
number, converted once; unknown keys, wrong types and bad values rejected
with one line naming file, key and value.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any

from llpmodel.coupling.llp.activation import IDLE_ROWS, ActivationConfig
from llpmodel.coupling.cases.case import CaseError, GeometryConfig, Reader, check_command, read_geometry, read_integer, read_toml
from llpmodel.coupling.limits import excess
from llpmodel.coupling.llp.units import parse_quantity
from llpmodel.mech.material import Elastic
from llpmodel.mech.quasistatic import MechParams

MODES = ("coordinated", "uncoordinated")
#: Newton's start in each step (llpmodel.mech.quasistatic.QuasiStatic.predictor): "wave" extrapolates the
#: activation's period exactly, "quadratic" is the plain extrapolation of the releases before it,
#: "cycle" the better of the wave's and the last cycle's (QuasiStatic.cycle_prediction)
PREDICTORS = ("wave", "quadratic", "cycle")
#: the precision of the factorised tangent of Newton's corrections (mech/linear.py)
FACTORS = ("double", "single")
#: the BDF formula of the ECM's strain rate (llpmodel.mech.quasistatic.QuasiStatic.ecm_rate), by its order
ECM_RATES = {f"bdf{k}": k for k in range(2, 7)}
#: the 2D reading (ledger M2): plane strain, or plane stress through the equivalent constants
PLANES = ("strain", "stress")
#: the relative residual below which a correction made with a reused tangent ends Newton
#: (docs/mechanics.md, "Accepted states"); 0: the correction alone decides
RESIDUAL_TOL = 0.01

_SECTIONS = {
    "case": {"description", "seed"},
    "geometry": {"L", "l", "rc", "lf", "lr", "front_rows", "mesh_size"},
    "mechanics": {"E_se", "nu_se", "E_fe", "nu_fe", "mu_fv", "E_ecm", "nu_ecm", "mu_ecm",
                  "mu_f", "mu_r", "density", "plane"},
    "activation": {"mode", "alpha_c", "alpha_uc_max", "period", "period_uc", "phase_lag",
                   "rows_per_period", "coordinated_rows", "reversed", "idle_rows", "c4"},
    "run": {"cycles", "steps_per_cycle", "snapshots", "checkpoint_every"},
    "solver": {"du_tol", "predictor", "refresh_ratio", "factor", "threads", "ecm_rate", "residual_tol"},
}


@dataclass(frozen=True)
class MechRun:
    cycles: int
    steps_per_cycle: int
    snapshots: int
    #: cycles between checkpoints (None: every few minutes of wall time; coupling/run/checkpoint.py)
    checkpoint_every: int | None = None


@dataclass(frozen=True)
class MechCase:
    name: str
    description: str
    source: str
    seed: int
    geometry: GeometryConfig
    #: the constants the plane-strain solver uses: under ``plane = "stress"`` the plane-stress
    #: equivalents of the case file's (:func:`plane_stress`)
    params: MechParams
    plane: str
    density: float
    mode: str
    activation: ActivationConfig
    c4: float
    run: MechRun
    du_tol: float
    predictor: str
    refresh_ratio: float
    factor: str = "double"
    #: the linear solver's threads: part of the configuration, since the bits depend on it
    threads: int = 1
    #: the ECM strain rate's BDF formula (:data:`ECM_RATES`)
    ecm_rate: str = "bdf2"
    #: Newton ends on a reused tangent only below this relative residual too (0: on the correction
    #: alone); llpmodel.mech.quasistatic.QuasiStatic's ``residual_tol``
    residual_tol: float = RESIDUAL_TOL

    def with_overrides(self, cycles: int | None = None, mesh_size: float | None = None) -> MechCase:
        case = self
        if cycles is not None:
            if cycles < 1:
                raise CaseError(f"--cycles: {cycles!r}: must be a whole number >= 1")
            case = replace(case, run=replace(case.run, cycles=int(cycles)))
            if why := case.too_long():
                raise CaseError(f"--cycles: {cycles!r}: {why}")
        if mesh_size is not None:
            case = replace(case, geometry=case.geometry.with_mesh_size(mesh_size))
        return case

    def too_long(self) -> str | None:
        """Why this run's series cannot be held (:mod:`llpmodel.coupling.limits`): its mechanics steps; None
        when they can."""
        return excess(self.run.cycles * self.run.steps_per_cycle, "mechanics steps", "LLP_MAX_STEPS")

    def newton(self) -> dict[str, Any]:
        """The Newton loop's options, as :class:`llpmodel.mech.quasistatic.QuasiStatic` takes them."""
        return {"du_tol": self.du_tol, "refresh_ratio": self.refresh_ratio,
                "period": self.activation.period if self.predictor in ("wave", "cycle") else None,
                "cycle_predictor": self.predictor == "cycle",
                "single_factor": self.factor == "single", "threads": self.threads,
                "ecm_order": ECM_RATES[self.ecm_rate], "residual_tol": self.residual_tol or None,
                # the accepted state's own residual once a cycle: the run's health (coupling/run/steptrackers.py)
                "audit_every": self.run.steps_per_cycle}

    def resolved(self) -> dict[str, Any]:
        out = asdict(self)
        out["units"] = {"length": "um", "time": "s", "stress": "kPa", "viscosity": "kPa s",
                        "friction": "kPa s/um", "density": "kg/m^3", "strain": "1", "phase": "rad"}
        return out


def plane_stress(m: Elastic) -> Elastic:
    """The constants under which the plane-strain law is plane stress at small strain (ledger M2):
    the same shear modulus and lambda* = 2 lambda mu / (lambda + 2 mu)."""
    return Elastic(m.E * (1 + 2 * m.nu) / (1 + m.nu) ** 2, m.nu / (1 + m.nu))


def _elastic(r: Reader, E: str, nu: str) -> Elastic:
    modulus = r.quantity("mechanics", E, "stress", positive=True)
    ratio = r.number("mechanics", nu, low=-0.999, high=0.499)
    return Elastic(modulus, ratio)


def load_mech_case(path: str | Path, data: dict[str, Any] | None = None, where: str | None = None) -> MechCase:
    """Read and validate one mechanics case file (``data``, ``where``: as :func:`llpmodel.coupling.cases.case.load_case`)."""
    path = Path(path)
    raw = read_toml(path) if data is None else data
    check_command(where or path, raw, "llp mech")
    r = Reader(where or path, raw, _SECTIONS, {"solver"})
    geometry = read_geometry(r)
    params = MechParams(
        solid=_elastic(r, "E_se", "nu_se"),
        fluid=_elastic(r, "E_fe", "nu_fe"),
        mu_fv=r.quantity("mechanics", "mu_fv", "viscosity", positive=True),
        ecm=_elastic(r, "E_ecm", "nu_ecm"),
        mu_ecm=r.quantity("mechanics", "mu_ecm", "viscosity"),
        mu_front=r.quantity("mechanics", "mu_f", "friction", positive=True),
        mu_rear=r.quantity("mechanics", "mu_r", "friction", positive=True),
    )
    plane = r.name("mechanics", "plane", PLANES, default="strain")
    if plane == "stress":
        params = replace(params, solid=plane_stress(params.solid), fluid=plane_stress(params.fluid),
                         ecm=plane_stress(params.ecm))
    cell_length = 2.0 * geometry.rc
    periods = r.get("activation", "period_uc")
    if not (isinstance(periods, list) and len(periods) == 2):
        raise r.fail("activation.period_uc", periods, 'give two times, such as ["60 s", "120 s"]')
    bounds = []
    for k, p in enumerate(periods):
        try:
            bounds.append(parse_quantity(p, "time"))
        except ValueError as err:
            raise r.fail(f"activation.period_uc[{k}]", p, str(err)) from None
    if not 0 < bounds[0] <= bounds[1]:
        raise r.fail("activation.period_uc", periods, "need 0 < low <= high")
    rows = r.get("activation", "coordinated_rows", [])
    n_rows = round(2 * geometry.L / cell_length)
    if not (isinstance(rows, list) and all(isinstance(i, int) and not isinstance(i, bool)
                                           and 1 <= i <= n_rows for i in rows)):
        raise r.fail("activation.coordinated_rows", rows, f"must be a list of row numbers 1..{n_rows} ([] = all)")
    reversed_ = r.get("activation", "reversed", False)
    if not isinstance(reversed_, bool):
        raise r.fail("activation.reversed", reversed_, "must be true or false")
    seed = r.get("case", "seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise r.fail("case.seed", seed, "must be a whole number >= 0")
    activation = ActivationConfig(
        # Eq. 31's amplitudes are length changes of the 2 rc cell (ledger A1)
        strain_c=r.quantity("activation", "alpha_c", "length") / cell_length,
        strain_uc_max=r.quantity("activation", "alpha_uc_max", "length") / cell_length,
        period=r.quantity("activation", "period", "time", positive=True),
        period_uc=(bounds[0], bounds[1]),
        phase_lag=r.number("activation", "phase_lag", low=-2 * math.pi, high=2 * math.pi),
        rows_per_period=r.number("activation", "rows_per_period", positive=True, high=1e6),
        coordinated_rows=tuple(rows),
        reversed=reversed_,
        idle_rows=r.name("activation", "idle_rows", IDLE_ROWS, default="uncoordinated"),
        seed=seed,
    )
    if activation.strain_c >= 1.0 or activation.strain_uc_max >= 1.0:
        raise r.fail("activation.alpha_c", r.get("activation", "alpha_c"),
                     f"an amplitude of a whole cell length ({cell_length:g} µm) or more collapses the cell")
    case = MechCase(
        name=path.stem,
        description=r.text("case", "description"),
        source=str(path),
        seed=seed,
        geometry=geometry,
        params=params,
        plane=plane,
        density=r.quantity("mechanics", "density", "density", positive=True),
        mode=r.name("activation", "mode", MODES),
        activation=activation,
        c4=r.number("activation", "c4", high=1.0),
        run=MechRun(cycles=read_integer(r, "run", "cycles"),
                    steps_per_cycle=read_integer(r, "run", "steps_per_cycle"),
                    snapshots=read_integer(r, "run", "snapshots"),
                    checkpoint_every=read_integer(r, "run", "checkpoint_every", default=None)),
        du_tol=r.quantity("solver", "du_tol", "length", default="1e-3 um", positive=True),
        predictor=r.name("solver", "predictor", PREDICTORS, default="wave"),
        refresh_ratio=r.number("solver", "refresh_ratio", default=0.6, positive=True, high=1.0),
        factor=r.name("solver", "factor", FACTORS, default="double"),
        threads=read_integer(r, "solver", "threads", default=1),
        ecm_rate=r.name("solver", "ecm_rate", ECM_RATES, default="bdf2"),
        residual_tol=r.number("solver", "residual_tol", default=RESIDUAL_TOL, high=1.0),
    )
    if why := case.too_long():
        raise r.fail("run.cycles", r.get("run", "cycles"), why)
    if why := excess(case.run.snapshots, "snapshots", "LLP_MAX_SNAPSHOTS"):
        raise r.fail("run.snapshots", r.get("run", "snapshots"), why)
    return case
