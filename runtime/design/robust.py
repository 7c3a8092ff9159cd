"""Mixed-sensitivity H-infinity (or H2) velocity controller for the two-mass plant (paper,
section 4.2: robust control), designed at build time with python-control (slycot's SB10AD
and SB10HD), discretised, and run per cycle as a state-space update in plain floats.

Generalised plant (continuous time, the controller measures only e = r - w_m):

    w1 = r [rad/s]  w2 = load torque / load_torque_nm        u = torque command [N*m]
    z1 = W1(s) e    W1 = (s/M + w_b) / (s + A w_b)           sensitivity: bandwidth w_b [rad/s],
                                                              peak M, low-frequency error A
                                                              (H2: without the s/M term)
    z2 = W2(s) u    W2 = (1/k_max) (s/w_u + 1)/(s/(30 w_u) + 1)  control effort: the allowed
                                                              gain k_max [N*m/(rad/s)] up to w_u
    z3 = q_twist th                                           the shaft twist [rad] (the flexible
                                                              mode is penalised where the load
                                                              torque excites it)

The plant is eq. (1) with viscous friction and the current-loop lag of eq. (7); the network
delay plus half a period of zero-order hold plus the period of computation enter as a
first-order Pade approximant. The continuous controller is discretised by Tustin's rule at
the loop period; its closed loop is then checked against the exact discrete plant of the
simulator (runtime.design.loopmodel.plant_ss), not the approximant.

Per cycle: u = C x + D e, x <- A x + B e + L (sat(u) - u) (preallocated lists, no
allocation): Hanus' conditioning in observer form. Unclamped the correction is exactly zero;
clamped, the state is driven by A - L C (stable) and the applied torque instead of by the
controller's own near-integrator and, for the H-infinity design, its unstable pair. L is a
Kalman predictor gain of the controller's own model (anti_windup_gain), designed at build
time. Holding the state instead (as before) leaves only D e to bring the output back inside
the limit, and the H2 design's D is small (0.0014 N*m per rad/s): its 10 rad/s step stuck at
the limit, overshot 123 % and tripped the twist limit.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np

from runtime.blocks.statespace import StateSpaceController
from runtime.config.load import Experiment
from runtime.config.schema import PlantParams
from runtime.design.models import design_plant


class RobustDesignError(ValueError):
    """The synthesis found no controller for these weights (the message says which)."""


@dataclass(frozen=True)
class RobustWeights:
    """The mixed-sensitivity weights (see the module docstring)."""

    bandwidth_rad_s: float = 30.0  # w_b: |S| < 1 roughly below it
    peak_sensitivity: float = 2.0  # M: the allowed peak of |S|
    low_frequency_error: float = 1e-4  # A: |S(0)| (near-integral action; 0 would put a pole on the axis)
    control_gain_max: float = 0.3  # k_max [N*m/(rad/s)]: |K S| allowed at low frequency
    control_rolloff_rad_s: float = 200.0  # w_u [rad/s]: above it the allowed |K S| falls
    load_torque_nm: float = 0.1  # scale of the load-torque disturbance input [N*m]
    q_twist: float = 10.0  # weight on the twist [1/rad]


@dataclass(frozen=True)
class RobustDesign:
    """A synthesised controller: e [rad/s] -> u [N*m]."""

    method: str  # "hinf" or "h2"
    controller: object  # control.StateSpace, continuous
    discrete: object  # control.StateSpace, Tustin at dt_s
    norm: float  # the achieved closed-loop H-infinity norm (gamma) or H2 norm of z/w
    generalised_plant: object  # control.StateSpace: inputs (w1, w2, u), outputs (z1, z2, z3, e)
    dt_s: float


def generalised_plant(plant: PlantParams, dt_s: float, weights: RobustWeights, strictly_proper: bool = False):
    """P(s) of the module docstring: inputs (w1, w2, u), outputs (z1, z2, z3, e). With
    strictly_proper W1 = w_b / (s + A w_b) (no 1/M feedthrough): the H2 problem needs no
    direct path from w to z (D11 = 0), else its norm is infinite."""
    import control  # build time only

    from runtime.design.discretisation import continuous_model

    states, a, b_cmd, b_extra = continuous_model(plant)
    if "tm" not in states:
        raise RobustDesignError("robust design needs a current-loop lag (plant.current_loop_lag_s > 0)")
    keep = [states.index(s) for s in ("th", "wm", "wl", "tm")]
    b = np.hstack([b_cmd[keep, :1], b_extra[keep, 1:2]])  # the motor command, the load torque
    c = np.zeros((2, 4))
    c[0, 1] = c[1, 0] = 1.0  # w_m, twist
    g = control.ss(a[np.ix_(keep, keep)], b, c, np.zeros((2, 2)), inputs=["tau", "dl"], outputs=["wm", "th"], name="G")
    delay_s = plant.network_delay_s + 1.5 * dt_s  # network + ZOH (half a period) + computation (a period)
    delay = control.ss(control.tf(*control.pade(delay_s, 1)), inputs="u", outputs="tau", name="delay")
    w = weights
    w1 = control.ss(control.tf([0.0 if strictly_proper else 1.0 / w.peak_sensitivity, w.bandwidth_rad_s], [1.0, w.bandwidth_rad_s * w.low_frequency_error]),
                    inputs="e", outputs="z1", name="W1")
    wu = w.control_rolloff_rad_s
    w2 = control.ss(control.tf([1.0 / (w.control_gain_max * wu), 1.0 / w.control_gain_max], [1.0 / (30.0 * wu), 1.0]),
                    inputs="u", outputs="z2", name="W2")
    wd = control.ss([], [], [], [[w.load_torque_nm]], inputs="w2", outputs="dl", name="Wd")
    wt = control.ss([], [], [], [[w.q_twist]], inputs="th", outputs="z3", name="Wt")
    error = control.summing_junction(inputs=["w1", "-wm"], output="e", name="error")
    return control.interconnect([g, delay, w1, w2, wd, wt, error], inplist=["w1", "w2", "u"],
                                outlist=["z1", "z2", "z3", "e"])


def synthesise(plant: PlantParams, dt_s: float, weights: RobustWeights, method: str = "hinf") -> RobustDesign:
    """The controller minimising the H-infinity (or H2) norm from (w1, w2) to (z1, z2, z3).

    Raises:
        RobustDesignError: no stabilising controller for these weights, or slycot missing.
    """
    import control

    p = generalised_plant(plant, dt_s, weights, strictly_proper=method == "h2")
    try:
        if method == "hinf":
            k, _, norm, rcond = control.hinfsyn(p, 1, 1)
            if min(rcond) < _RCOND_MIN:  # SB10AD solved, but its Riccati solutions are not to be trusted
                raise RobustDesignError(f"hinf synthesis is ill-conditioned for these weights (rcond {min(rcond):.1e} "
                                        f"< {_RCOND_MIN:g}): lower robust.load_torque_nm ({weights.load_torque_nm:g}), "
                                        f"robust.q_twist ({weights.q_twist:g}) or robust.bandwidth_rad_s "
                                        f"({weights.bandwidth_rad_s:g})")
        else:
            k = control.h2syn(p, 1, 1)
            norm = control.system_norm(p.lft(k, 1, 1), p=2, print_warning=False)
    except RobustDesignError:
        raise
    except ImportError as exc:
        raise RobustDesignError(f"{method} synthesis needs slycot (pip install slycot): {exc}") from exc
    except (ValueError, ArithmeticError, np.linalg.LinAlgError) as exc:  # slycot's SB10AD/SB10HD errors
        raise RobustDesignError(f"{method} synthesis found no stabilising controller for the robust weights "
                                f"{weights}: {exc}") from exc
    k = drop_fast_modes(k, 10.0 / dt_s)
    return RobustDesign(method, k, control.c2d(k, dt_s, "tustin"), float(norm), p, dt_s)


_RCOND_MIN = 1e-8  # below it gamma and the achieved norm were seen to differ by percent


def drop_fast_modes(k, limit_rad_s: float):
    """K with its modes faster than limit_rad_s residualised (their DC gain kept): the
    synthesis leaves a near-infinite pole (from the biproper W2) that Tustin's rule would
    put at z = -1, an undamped ringing at the Nyquist frequency."""
    import control

    modal, _ = control.canonical_form(k, "modal")
    fast = [i for i in range(modal.nstates) if abs(modal.A[i, i]) > limit_rad_s]
    if not fast:
        return k
    with warnings.catch_warnings():
        # modred warns whenever K has a pole at 0 (the integral action K keeps); only the
        # fast modes are residualised, and they are stable, so their DC gain is well defined
        warnings.filterwarnings("ignore", "System is unstable", UserWarning)
        return control.modred(modal, fast, method="matchdc")


def discrete_closed_loop_poles(plant: PlantParams, design: RobustDesign) -> np.ndarray:
    """Poles of the discrete controller on the simulator's exact plant (torque -> w_m),
    without the plant's unobservable rigid positions."""
    import control

    from runtime.design.loopmodel import plant_ss

    g = control.minreal(plant_ss(plant, design.dt_s)[1, 0], tol=1e-9, verbose=False)
    return control.feedback(g * design.discrete, 1).poles()


ANTI_WINDUP_MISMATCH = 1.0  # rho: the output error's variance beyond D^2 (see anti_windup_gain)


def anti_windup_gain(a: np.ndarray, b: np.ndarray, c: np.ndarray, d: float,
                     mismatch: float = ANTI_WINDUP_MISMATCH) -> np.ndarray:
    """L for StateSpaceController: the Kalman predictor gain of the controller's own model
    x+ = A x + B e, u = C x + D e, with e white and unknown (the process noise B e and the
    output noise D e are then correlated) plus an independent output noise of variance
    mismatch * D^2. Requires D != 0 (both shipped designs are biproper).

    With mismatch -> 0 this is Hanus' L = B / D whenever the controller's zeros (the
    eigenvalues of A - B C / D) are stable; but the H2 design has a zero at z = -1 (Tustin)
    and a pair in the right half plane (1.7 +- 256j rad/s), where B / D leaves A - L C
    unstable, and the H-infinity design's zeros (-4.4 +- 246j rad/s) that cancel the shaft's
    resonance are damped only 0.018. The filter reflects and moves them instead, so A - L C
    is stable for any such K; mismatch = 1 gave the smallest 10 rad/s step overshoot on the
    simulator of the values tried (0.01, 1, 100). Build time only (scipy's DARE).

    Raises:
        RobustDesignError: D == 0 (a strictly proper controller needs a designed L).
    """
    from scipy.linalg import solve_discrete_are

    if d == 0.0:
        raise RobustDesignError("the anti-windup gain needs a biproper controller (D != 0)")
    bc, cr = np.asarray(b, dtype=float).reshape(-1, 1), np.asarray(c, dtype=float).reshape(1, -1)
    cross = bc * d
    output_var = np.array([[d * d * (1.0 + mismatch)]])
    x = solve_discrete_are(np.asarray(a).T, cr.T, bc @ bc.T, output_var, s=cross)
    gain = (a @ x @ cr.T + cross) @ np.linalg.inv(cr @ x @ cr.T + output_var)
    return gain.ravel()


def state_space_controller(design: RobustDesign, limit_nm: float) -> StateSpaceController:
    """The design's discrete controller with the anti-windup gain of anti_windup_gain()."""
    k = design.discrete
    d = float(np.asarray(k.D).ravel()[0])
    return StateSpaceController(k.A, k.B, k.C, d, limit_nm, anti_windup_gain(k.A, k.B, k.C, d))


DESIGNS_KEPT = 8  # syntheses remembered per process (design_robust)
_designs: dict[tuple[str, float, RobustWeights, str], RobustDesign] = {}


def design_robust(experiment: Experiment) -> RobustDesign:
    """The preset's synthesis (build time: python-control and slycot, 0.3-0.4 s).

    One run asks for it several times (the controller, the lesson's norm, the analysis and
    the predicted figures of each side), so a synthesis is kept per process for the same
    plant numbers, period, weights and method: the inputs it is a function of, whatever
    file or override they came from. A failed synthesis is not kept."""
    spec, rig = experiment.preset.robust, experiment.rig
    plant = design_plant(spec.model, rig, experiment.preset_path)
    weights = RobustWeights(spec.bandwidth_rad_s, spec.peak_sensitivity, spec.low_frequency_error,
                            spec.control_gain_max, spec.control_rolloff_rad_s, spec.load_torque_nm, spec.q_twist)
    key = (plant.model_dump_json(), rig.period_s, weights, spec.type)
    design = _designs.get(key)
    if design is None:
        design = synthesise(plant, rig.period_s, weights, spec.type)
        if len(_designs) >= DESIGNS_KEPT:
            _designs.pop(next(iter(_designs)))  # the oldest
        _designs[key] = design
    return design
