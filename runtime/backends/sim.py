"""The simulator backend: the two-mass plant of DESIGN 5 with switchable non-idealities.

`read` samples the plant at the start of a cycle, `write` holds both torque commands over
the period and advances the plant by exactly one period (see `sim_plant`). The
non-idealities of `rig.sim`, each off unless configured:

- torque saturation: each command clamped at limits.torque_limit_nm before the delay;
- Coulomb friction on each side with stiction: a torque below the level holds a mass at
  rest (part of the plant's step, `sim_plant`, since sticking depends on the step's end);
- torque ripple (while the drive is on) and cogging: harmonics of the motor angle;
- load imbalance: amplitude * sin(load angle + phase) on the load;
- encoder quantisation: positions floor(phi / q) * q with q = 2*pi / counts_per_rev;
- white Gaussian measurement noise, seeded (numpy PCG64): equal seeds, equal runs.
- higher bending modes of the shaft: linear, so part of the plant's exact step
  (`sim_plant`, runtime.config.bending), not a nonlinear term here.

The nonlinear torques are evaluated from the state at the start of the step and held over
it, acting on the masses directly (not through the current loop).

`read` and `write` run every cycle, so like the plant's step they are compiled at
construction from the non-idealities that are on, and bound per lifecycle state: before
`open` and after `close` the class methods raise; while open but disabled `write` ignores
the commands; `enable` binds the one that applies them. No per-cycle flag is tested.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np

from runtime.backends.base import BackendStatus, Sensors
from runtime.backends.sim_plant import TwoMassPlant, compile_function, literal
from runtime.config.schema import Harmonic, Rig, SimOptions
from runtime.errors import BackendError

NOISE_BLOCK_READS = 4096  # noise is drawn this many reads at a time, not one call per read
# (Sensors field, plant attribute, Noise field) in the order the noise is drawn
_CHANNELS = (
    ("motor_position_rad", "motor_position_rad", "position_rad"),
    ("motor_velocity_rad_s", "motor_velocity_rad_s", "velocity_rad_s"),
    ("motor_torque_nm", "motor_torque_nm", "torque_nm"),
    ("load_position_rad", "load_position_rad", "position_rad"),
    ("load_velocity_rad_s", "load_velocity_rad_s", "velocity_rad_s"),
    ("load_torque_nm", "load_torque_nm", "torque_nm"),
)


class NoiseBlock:
    """Seeded standard deviations * N(0, 1), drawn a block at a time into one reused list."""

    __slots__ = ("_rng", "_sigmas", "index", "values")

    def __init__(self, sigmas: list[float]) -> None:
        self._sigmas = np.asarray(sigmas, dtype=float)
        self.values = [0.0] * (NOISE_BLOCK_READS * len(sigmas))
        self.index = 0
        self._rng: np.random.Generator | None = None  # set by `restart`, at `open`

    def restart(self, seed: int) -> None:
        """Start the sequence of `seed` again: the same seed gives the same readings."""
        self._rng = np.random.Generator(np.random.PCG64(seed))
        self.refill()

    def refill(self) -> int:
        """Draw the next block in place; returns the index of its first value (0)."""
        assert self._rng is not None, "restart(seed) first"
        block = self._rng.standard_normal((NOISE_BLOCK_READS, len(self._sigmas))) * self._sigmas
        self.values[:] = block.ravel().tolist()
        self.index = 0
        return 0


# ----------------------------------------------------------------- generated read


def _read_source(sim: SimOptions) -> tuple[str, list[float]]:
    """Source of `read(into)` and the noise standard deviations of its noisy channels."""
    sigmas: list[float] = []
    lines = []
    for field, attribute, noise_field in _CHANNELS:
        value = f"p.{attribute}"
        if sim.encoder_quantization and field.endswith("position_rad"):
            counts_per_rad = sim.encoder_counts_per_rev / (2.0 * math.pi)
            value = f"floor({value} * {literal(counts_per_rad)}) * {literal(1.0 / counts_per_rad)}"
        sigma = getattr(sim.noise, noise_field) if sim.noise else 0.0
        if sigma > 0.0:
            value += f" + nv[i + {len(sigmas)}]" if sigmas else " + nv[i]"
            sigmas.append(sigma)
        lines.append(f"into.{field} = {value}")
    lines += ["into.bus_ok = True", "into.drive_fault_code = 0", "into.load_drive_fault_code = 0"]
    if sigmas:  # nv: the current noise block, len(sigmas) values per read
        end = len(sigmas) * NOISE_BLOCK_READS
        advance = f"nz.index = nz.refill() if i == {end - len(sigmas)} else i + {len(sigmas)}"
        lines = ["i = nz.index"] + lines + [advance]
    return "def read(into):\n" + "".join(f"    {line}\n" for line in lines), sigmas


# ---------------------------------------------------------------- generated write


def _harmonics(harmonics: list[Harmonic], angle: str) -> list[str]:
    """Terms amplitude * sin(order * angle + phase) of ripple or cogging."""
    terms = []
    for h in harmonics:
        if h.amplitude_nm == 0.0:
            continue
        argument = angle if h.order == 1 else f"{literal(h.order)}*{angle}"
        argument += f" + {literal(h.phase_rad)}" if h.phase_rad else ""
        terms.append(f"{literal(h.amplitude_nm)}*sin({argument})")
    return terms


def _nonlinear_lines(sim: SimOptions, drive_on: bool) -> list[str]:
    """Lines setting em, el: the nonlinear torques [N*m] on the motor and the load; [] if none."""
    motor = _harmonics(sim.cogging + (sim.torque_ripple if drive_on else []), "pm")
    imbalance = sim.load_imbalance
    load = _harmonics([Harmonic(order=1, amplitude_nm=imbalance.amplitude_nm,
                                phase_rad=imbalance.phase_rad)], "pl") if imbalance else []
    lines = (["pm = p.motor_position_rad"] if motor else []) + (["pl = p.load_position_rad"] if load else [])
    lines += [f"em = {' + '.join(motor) or '0.0'}", f"el = {' + '.join(load) or '0.0'}"]
    return [] if lines == ["em = 0.0", "el = 0.0"] else lines


def _command_lines(rig: Rig) -> list[str]:
    """Lines checking both commands and clamping them (torque saturation) into um, ul."""
    lines = ["um = motor_torque_nm", "ul = load_torque_nm",
             "if (um - um) or (ul - ul):",  # NaN or infinity: refuse, before the plant sees it
             "    raise BackendError(f'torque command is not finite: motor {um!r}, load {ul!r} N*m')"]
    if rig.sim.torque_saturation:
        limit = rig.limits.torque_limit_nm
        for u in ("um", "ul"):
            lines += [f"if {u} > {literal(limit)}: {u} = {literal(limit)}", f"elif {u} < {literal(-limit)}: {u} = {literal(-limit)}"]
    return lines


def _write_source(rig: Rig, drive_on: bool, external_nm: tuple[float, float] = (0.0, 0.0)) -> str:
    """Source of `write(motor_torque_nm, load_torque_nm)`; with the drives off it applies 0.

    `external_nm`: torques on the motor and load masses from outside the drives (fault
    injection, runtime/backends/faults.py); they act whether the drives are on or off."""
    lines = _command_lines(rig) if drive_on else ["um = ul = 0.0"]
    nonlinear = _nonlinear_lines(rig.sim, drive_on)
    if external_nm != (0.0, 0.0):
        nonlinear = (nonlinear or ["em = 0.0", "el = 0.0"]) + [f"em += {literal(external_nm[0])}", f"el += {literal(external_nm[1])}"]
    lines += nonlinear + [f"step(um, ul{', em, el' if nonlinear else ''})"]
    return "def write(motor_torque_nm, load_torque_nm):\n" + "".join(f"    {line}\n" for line in lines)


# ------------------------------------------------------------------------ backend


class SimBackend:
    """Simulated bench (implements `runtime.backends.base.PlantBackend`).

    Attributes:
        period_s: loop period, the plant's discretisation step.
        plant: the linear plant, exposed for tests and fault injection.
        seed: the noise seed; `seed` overrides `rig.sim.seed`.
    """

    def __init__(self, rig: Rig, seed: int | None = None) -> None:
        if rig.backend != "sim":
            raise BackendError(f"rig {rig.name!r} has backend {rig.backend!r}; the simulator needs 'sim'")
        seed = rig.sim.seed if seed is None else seed
        if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
            raise BackendError(f"simulator seed must be a non-negative integer, got {seed!r}")
        self.rig, self.seed, self.period_s = rig, seed, rig.period_s
        friction = rig.sim.coulomb_friction
        coulomb_nm = (friction.motor_nm, friction.load_nm) if friction else (0.0, 0.0)
        self.plant = TwoMassPlant(rig.plant, rig.period_s, rig.sim.bending_modes, coulomb_nm)
        self.sources: dict[str, str] = {}  # generated code, for the curious and for tests
        self._read_open, self._noise = self._compile_read()
        self._write_on = self._compile_write(drive_on=True)
        self._write_off = self._compile_write(drive_on=False)
        self._opened = self._enabled = False

    def _compile(self, key: str, name: str, source: str, extra: dict[str, Any]) -> Callable[..., None]:
        """Compile the generated function `name` against this backend's plant."""
        self.sources[key] = source
        namespace = {"p": self.plant, "BackendError": BackendError, **extra}
        return compile_function(source, name, namespace)

    def _compile_read(self) -> tuple[Callable[[Sensors], None], NoiseBlock | None]:
        source, sigmas = _read_source(self.rig.sim)
        noise = NoiseBlock(sigmas) if sigmas else None
        extra = {"floor": math.floor, "nz": noise, "nv": noise.values if noise else None}
        return self._compile("read", "read", source, extra), noise

    def _compile_write(self, drive_on: bool, external_nm: tuple[float, float] = (0.0, 0.0)
                       ) -> Callable[[float, float], None]:
        key = "write_enabled" if drive_on else "write_disabled"
        extra = {"step": self.plant.step, "sin": math.sin}
        return self._compile(key, "write", _write_source(self.rig, drive_on, external_nm), extra)

    def set_external_torque(self, motor_nm: float, load_nm: float) -> None:
        """Torques [N*m] on the motor and load masses from outside the drives, from the
        next `write` on, with the drives on or off (fault injection); (0, 0) removes them."""
        for name, value in (("motor", motor_nm), ("load", load_nm)):
            if not math.isfinite(value):
                raise BackendError(f"external torque on the {name} must be finite, got {value!r}")
        external = (float(motor_nm), float(load_nm))
        self._write_on = self._compile_write(drive_on=True, external_nm=external)
        self._write_off = self._compile_write(drive_on=False, external_nm=external)
        if self._opened:
            self.write = self._write_on if self._enabled else self._write_off  # type: ignore[method-assign]

    # -- lifecycle (PlantBackend) ------------------------------------------------------

    def open(self) -> None:
        """Plant at rest at zero, torque off, noise sequence restarted from the seed."""
        self.plant.reset()
        if self._noise is not None:
            self._noise.restart(self.seed)
        self.read = self._read_open  # type: ignore[method-assign]  # per-state binding, see above
        self.write = self._write_off  # type: ignore[method-assign]
        self._opened, self._enabled = True, False

    def enable(self) -> None:
        """Apply the commands from the next `write` on."""
        if not self._opened:
            raise BackendError("cannot enable the simulator: it is not open (call open() first)")
        self.write = self._write_on  # type: ignore[method-assign]
        self._enabled = True

    def disable(self) -> None:
        """Torque off at once: applied torques zero, commands in flight dropped."""
        self.plant.cut_torque()
        if self._opened:
            self.write = self._write_off  # type: ignore[method-assign]
        self._enabled = False

    def read(self, into: Sensors) -> None:
        """Fill `into` with the measurements at the start of the cycle (bound by `open`)."""
        raise BackendError("cannot read the simulator: it is not open (call open() first)")

    def write(self, motor_torque_nm: float, load_torque_nm: float) -> None:
        """Hold both commands over one period and advance the plant (bound by `open`)."""
        raise BackendError("cannot write to the simulator: it is not open (call open() first)")

    def status(self) -> BackendStatus:
        return BackendStatus(kind="sim", opened=self._opened, enabled=self._enabled,
                             detail=f"{self.rig.name}: {describe_options(self.rig)}")

    def close(self) -> None:
        """Torque off; `read` and `write` raise again until the next `open`."""
        self.disable()
        self.__dict__.pop("read", None)
        self.__dict__.pop("write", None)
        self._opened = False


def describe_options(rig: Rig) -> str:
    """One line naming the non-idealities that are on, "ideal" if none."""
    sim = rig.sim
    names = [
        f"torque saturation at {rig.limits.torque_limit_nm:g} N*m" if sim.torque_saturation else "",
        "Coulomb friction" if sim.coulomb_friction else "",
        f"torque ripple ({len(sim.torque_ripple)} harmonics)" if sim.torque_ripple else "",
        f"cogging ({len(sim.cogging)} harmonics)" if sim.cogging else "",
        "load imbalance" if sim.load_imbalance else "",
        f"encoder {sim.encoder_counts_per_rev} counts/rev" if sim.encoder_quantization else "",
        "measurement noise" if sim.noise else "",
        "bending modes at " + ", ".join(f"{m.frequency_rad_s:g}" for m in sim.bending_modes) + " rad/s"
        if sim.bending_modes else "",
    ]
    return ", ".join(n for n in names if n) or "ideal"
