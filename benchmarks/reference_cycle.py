"""The floor of the simulated cycle: the same arithmetic as velocity-pi on sim-paper,
written as one function with its state in closure cells and no objects in between.

One call is one cycle: read the plant state, step reference and load step, PI with the
derivative filter and conditional-integration anti-windup, the first-order torque
filter, the clamp, three checks (overspeed of each axis, shaft twist, torque
saturation), the ZOH plant step with current-loop lag and fractional network delay
(the same non-zero coefficients as the simulator's generated step), and one ring row
of every channel copied into a shared-memory ring.

It is what the modular cycle (runtime/loop/cycle.py) would cost with none of its
structure; the benchmark prints the ratio. It is a measuring stick, not a controller:
it has no latch, no safe stop and no second layer of interlocks.
"""

from __future__ import annotations

import math
from collections.abc import Callable

from runtime.backends.sim_plant import TwoMassPlant, compile_function, linear_sum
from runtime.config.load import Experiment
from runtime.telemetry.ring import _I_WRITE, SignalRing


def _plant_rows(plant: TwoMassPlant) -> dict[str, str]:
    """Each state's next value as a sum with literal coefficients, as the simulator's
    generated step writes it (structural zeros left out); the load drive's terms always."""
    model = plant.model
    if model.states != ("pm", "pl", "th", "wm", "wl", "tm", "tl") or model.whole_delay_periods:
        raise ValueError("the reference cycle needs a plant with current-loop lag and a sub-period delay")
    columns = [(model.phi[:, n], s) for n, s in enumerate(model.states) if n >= 2]
    columns += [(model.gamma_old[:, 0], "um_o"), (model.gamma_old[:, 1], "ul_o")]
    columns += [(model.gamma_new[:, 0], "um"), (model.gamma_new[:, 1], "ul")]
    rows = {}
    for r, name in enumerate(model.states):
        if name == "th":
            continue
        terms = [(float(c[r]), v.replace("th", "twist")) for c, v in columns if c[r] != 0.0]
        rows[name] = linear_sum(terms, name if name in ("pm", "pl") else "")
    return rows


_SOURCE = """
def factory():
    pm = pl = wm = wl = tm = tl = um_o = ul_o = 0.0
    i_term = rate = previous = filtered = 0.0
    cycle = saturated = written = 0

    def one_cycle():
        nonlocal pm, pl, wm, wl, tm, tl, um_o, ul_o, i_term, rate, previous, filtered
        nonlocal cycle, saturated, written
        t = cycle * {dt!r}
        twist = pm - pl
        error = ({ref_value!r} if t >= {ref_at!r} else 0.0) - wm     # step reference
        rate += {alpha_d!r} * ((wm - previous) * {inv_dt!r} - rate)  # PI, derivative filter
        previous = wm
        p = {kp!r} * error
        d = {minus_kd!r} * rate
        i = i_term + {ki_dt!r} * error
        u = p + i + d
        if -{limit!r} <= u <= {limit!r}:                                # conditional integration
            i_term = i
        else:
            u = {limit!r} if u > 0.0 else -{limit!r}
        filtered += {alpha_t!r} * (u - filtered)                       # torque low-pass
        um = {limit!r} if filtered > {limit!r} else -{limit!r} if filtered < -{limit!r} else filtered
        ul = {load_value!r} if t >= {load_at!r} else 0.0                # load step
        if wm > {over!r} or wm < -{over!r} or wl > {over!r} or wl < -{over!r}:  # check 1: overspeed
            um = ul = 0.0
        if twist > {twist_limit!r} or twist < -{twist_limit!r}:          # check 2: twist
            um = ul = 0.0
        saturated = saturated + 1 if um >= {limit!r} or um <= -{limit!r} else 0
        if saturated > {saturation_cycles!r}:                           # check 3: saturation
            um = ul = 0.0
        pm_ = {pm}
        pl_ = {pl}
        wm_ = {wm}
        wl_ = {wl}
        tm_ = {tm}
        tl_ = {tl}
        row[0] = cycle; row[1] = t; row[2] = pm; row[3] = wm; row[4] = um; row[5] = tm
        row[6] = pl; row[7] = wl; row[8] = ul; row[9] = tl; row[10] = twist
        row[12] = {ref_value!r}; row[14] = error; row[15] = {ref_value!r}; row[16] = wm
        row[17] = p; row[18] = i_term; row[19] = d; row[20] = filtered; row[21] = ul
        off = (written & {mask!r}) * {width!r}
        data[off:off + {width!r}] = row                                 # as SignalRing.push copies
        written += 1
        hdr[{write_slot!r}] = written                                   # and publishes
        pm, pl, wm, wl, tm, tl, um_o, ul_o = pm_, pl_, wm_, wl_, tm_, tl_, um, ul
        cycle += 1

    return one_cycle
"""


def make_reference_cycle(experiment: Experiment, ring: SignalRing) -> Callable[[], None]:
    """One cycle of velocity-pi's arithmetic per call (see the module docstring)."""
    rig, preset = experiment.rig, experiment.preset
    pid, dt = preset.controller.velocity, rig.period_s
    values = _plant_rows(TwoMassPlant(rig.plant, dt)) | {
        "dt": dt, "inv_dt": 1.0 / dt, "kp": pid.kp, "ki_dt": pid.ki * dt, "minus_kd": -pid.kd,
        "alpha_d": -math.expm1(-dt / pid.derivative_filter_s),
        "alpha_t": -math.expm1(-2.0 * math.pi * preset.controller.torque_filter.cutoff_hz * dt),
        "limit": rig.limits.torque_limit_nm, "over": rig.limits.overspeed_rad_s,
        "twist_limit": rig.limits.twist_limit_rad,
        "saturation_cycles": round(rig.limits.torque_saturation_trip_s / dt),
        "ref_at": preset.reference.at_s, "ref_value": preset.reference.value,
        "load_at": preset.load_torque.at_s, "load_value": preset.load_torque.value,
        "mask": ring._mask, "width": len(ring.channels), "write_slot": _I_WRITE}  # noqa: SLF001
    namespace = {"row": ring.new_row(), "data": ring._data, "hdr": ring._hdr}  # noqa: SLF001 - as push
    return compile_function(_SOURCE.format(**values), "factory", namespace)()
