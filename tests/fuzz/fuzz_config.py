"""A seeded mutator over preset files, rig files and `--set` values, through check/load.

    python tests/fuzz/fuzz_config.py --cases 2000 --seed 1     # the full run (a few minutes)

Every case writes a mutated preset (and sometimes a mutated rig, a FIFO, a device, a
huge file) to a scratch folder and calls `runtime.presets.load_preset`, which is what
`motionbench check` and `run` call. A case ends in one of:

* refused: a ConfigError whose every line names where (a file, `--set`, `--rig`); or
* accepted: then the rig's simulator is built and stepped for a few cycles, finitely;
* traceback: any other exception, or a ConfigError line that names nothing;
* hang: the case ran over CASE_TIMEOUT_S (SIGALRM interrupts it, a blocking open too).

The report counts each outcome and lists every distinct traceback and hang with the seed
of its case (`--only SEED` replays one). Exit 1 if there was any. tests/fuzz/test_fuzz_config.py
runs a smaller number of cases in the suite.
"""

from __future__ import annotations

import argparse
import math
import os
import random
import shutil
import signal
import sys
import tempfile
import time
import traceback
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import yaml

from runtime.backends.base import Sensors
from runtime.backends.sim import SimBackend
from runtime.config.load import presets_dir
from runtime.errors import ConfigError
from runtime.presets import load_preset

CASE_TIMEOUT_S = 20.0  # generous for a loaded machine; a hang is a case that never ends
PRESET_NAMES = ("velocity-pi", "position-cascade", "notch-prefilter", "identify-prbs", "shaper-zv", "lqr-observer")
RIG_NAMES = ("sim-paper", "sim-paper-real", "sim-paper-bending")

NASTY_SCALARS = [
    "010", "0x10", "0o17", "0b11", "1:30", "1_000", "1:30.5", ".nan", ".inf", "-.inf", "1e999", "-1e999", "5e-324",
    "-0", "0", "-1", "1e-320", "2.5e-308", "yes", "no", "on", "off", "~", "null", "''", '""', "[]", "{}",
    "!!python/object/apply:os.system ['true']", "!!binary aGVsbG8=", "!!timestamp 2001-12-14", "!!set {a, b}",
    "2001-12-14", "&a 1", "*a", "<<: {a: 1}", "| \n  text", "\"\\x00\"", "'\u00b2'", "\u0661\u0662", "NaN",
    "9" * 4301, "9" * 5000, "-" + "9" * 30, "1" + "0" * 400, "0." + "0" * 5000 + "1", "x" * 300,
]
NASTY_SET_PATHS = ["reference.items.\u00b2.at_s", "reference.items.\u0661.at_s", "reference.items." + "9" * 5000,
                   "reference.items.-1.at_s", "", ".", "a..b", "controller." * 40 + "kp", "x" * 5000,
                   "duration_s.x", "controller.velocity.kp.0", "tunable.controller.velocity.kp.min", "rig",
                   "name", "safety.twist_limit_rad", "reference", "controller.velocity"]


def leaf_paths(node: object, prefix: tuple = ()) -> list[tuple]:
    if isinstance(node, dict):
        return [p for k, v in node.items() for p in leaf_paths(v, (*prefix, k))]
    if isinstance(node, list):
        return [p for i, v in enumerate(node) for p in leaf_paths(v, (*prefix, i))]
    return [prefix]


@dataclass
class Case:
    """One generated input: files to write, the preset and rig to load, --set values."""

    seed: int
    how: str
    preset_text: str | bytes = ""
    rig_text: str | bytes | None = None
    special: str | None = None  # "fifo-preset", "fifo-rig", "device-rig", "dir-preset", "huge-preset"
    overrides: list[str] = field(default_factory=list)


class Mutator:
    """Cases from the shipped presets and rigs, each from its own seed (reproducible)."""

    def __init__(self) -> None:
        self.presets = {n: (presets_dir() / f"{n}.yaml").read_text() for n in PRESET_NAMES}
        self.rigs = {n: (presets_dir() / "rigs" / f"{n}.yaml").read_text() for n in RIG_NAMES}

    def case(self, seed: int) -> Case:
        rng = random.Random(seed)
        name = rng.choice(PRESET_NAMES)
        text = self.presets[name]
        how = rng.choice(["scalar", "scalar", "text", "nest", "duplicate", "aliases", "set", "set", "rig",
                          "special", "truncate", "bytes"])
        case = Case(seed, how, text)
        getattr(self, f"_{how}")(rng, case)
        return case

    # -- mutations -----------------------------------------------------------------------

    def _replace_value(self, rng: random.Random, text: str, new: str) -> str:
        lines = text.splitlines()
        spots = [i for i, line in enumerate(lines) if ":" in line and not line.lstrip().startswith("#")
                 and line.split(":", 1)[1].strip()]
        i = rng.choice(spots)
        key, _ = lines[i].split(":", 1)
        lines[i] = f"{key}: {new}"
        return "\n".join(lines) + "\n"

    def _scalar(self, rng: random.Random, case: Case) -> None:
        value = rng.choice(NASTY_SCALARS) if rng.random() < 0.8 else repr(rng.uniform(-1e6, 1e6))
        case.preset_text = self._replace_value(rng, str(case.preset_text), value)

    def _text(self, rng: random.Random, case: Case) -> None:
        text = str(case.preset_text)
        at = rng.randrange(len(text))
        junk = rng.choice(["\t", ":", "- ", "{", "}", "[", "]", "&x ", "*x ", "!!", "%YAML 1.1\n", "---\n", "...\n",
                           "\x00", "\x08", "\ufeff", "\ud7ff", "\u202e", "#", "'", '"', "\\", "\n  ", ": ["])
        case.preset_text = text[:at] + junk * rng.randint(1, 3) + text[at:]

    def _nest(self, rng: random.Random, case: Case) -> None:
        depth = rng.choice([10, 40, 100, 1000, 5000, 20000])
        opener, closer = rng.choice([("[", "]"), ("{a: ", "}")])
        case.preset_text = self._replace_value(rng, str(case.preset_text), opener * depth + "1" + closer * depth)

    def _duplicate(self, rng: random.Random, case: Case) -> None:
        lines = str(case.preset_text).splitlines()
        i = rng.randrange(len(lines))
        lines.insert(i + 1, lines[i])
        case.preset_text = "\n".join(lines) + "\n"

    def _aliases(self, rng: random.Random, case: Case) -> None:
        levels, width = rng.randint(2, 9), rng.randint(2, 10)
        bomb = ["z0: &z0 [1, 2]"] + [f"z{n}: &z{n} [{', '.join([f'*z{n - 1}'] * width)}]" for n in range(1, levels)]
        case.preset_text = str(case.preset_text) + "\n".join(bomb) + "\n"

    def _set(self, rng: random.Random, case: Case) -> None:
        data = yaml.safe_load(str(case.preset_text))
        paths = [".".join(map(str, p)) for p in leaf_paths(data)]
        for _ in range(rng.randint(1, 3)):
            path = rng.choice(paths) if rng.random() < 0.7 else rng.choice(NASTY_SET_PATHS)
            value = rng.choice(NASTY_SCALARS) if rng.random() < 0.7 else rng.choice(
                [repr(rng.uniform(-1e9, 1e9)), "x" * rng.choice([1, 100, 5000, 10_000_000]),
                 "".join(chr(rng.randrange(1, 0x3000)) for _ in range(rng.randint(1, 8)))])
            case.overrides.append(f"{path}={value}" if rng.random() < 0.95 else path)

    def _rig(self, rng: random.Random, case: Case) -> None:
        rig = self.rigs[rng.choice(RIG_NAMES)]
        if rng.random() < 0.3:  # a physical field at an edge: once passed check and crashed the loop
            field_name = rng.choice(["motor_inertia_kg_m2", "load_inertia_kg_m2", "current_loop_lag_s",
                                     "shaft_stiffness_nm_per_rad", "network_delay_s",
                                     "shaft_damping_nm_s_per_rad", "period_s"])
            value = rng.choice(["5e-324", "1e-320", "1e-300", "1e-12", "0", "1e300", "-0.0", "2.2e-308"])
            rig = "\n".join(f"{line.split(':')[0]}: {value}" if line.strip().startswith(field_name + ":") else line
                            for line in rig.splitlines()) + "\n"
        else:
            rig = self._replace_value(rng, rig, rng.choice(NASTY_SCALARS))
        case.rig_text = rig

    def _special(self, rng: random.Random, case: Case) -> None:
        case.special = rng.choice(["fifo-preset", "fifo-rig", "device-rig", "dir-preset", "huge-preset",
                                   "huge-rig", "empty-preset", "symlink-loop"])

    def _truncate(self, rng: random.Random, case: Case) -> None:
        text = str(case.preset_text)
        case.preset_text = text[: rng.randrange(len(text))]

    def _bytes(self, rng: random.Random, case: Case) -> None:
        raw = bytearray(str(case.preset_text).encode())
        for _ in range(rng.randint(1, 5)):
            raw[rng.randrange(len(raw))] = rng.randrange(256)
        case.preset_text = bytes(raw)


# ------------------------------------------------------------------------------ running

class CaseTimeout(Exception):
    pass


def _alarm(_signum: int, _frame: object) -> None:
    raise CaseTimeout


def prepare(case: Case, folder: Path) -> tuple[Path, Path | str | None]:
    """Write the case's files; returns (preset path, rig argument)."""
    preset, rig = folder / "case.yaml", None
    data = case.preset_text if isinstance(case.preset_text, bytes) else case.preset_text.encode()
    special = case.special or ""
    if special == "fifo-preset":
        os.mkfifo(preset)
    elif special == "dir-preset":
        preset.mkdir()
    elif special == "huge-preset":
        preset.write_bytes(data + b"notes: " + b"x" * 10_000_000 + b"\n")
    elif special == "empty-preset":
        preset.write_bytes(b"")
    elif special == "symlink-loop":
        preset.symlink_to(folder / "case.yaml")
    else:
        preset.write_bytes(data)
    if special in ("fifo-rig", "huge-rig", "device-rig") or case.rig_text is not None:
        rig = folder / "rig.yaml"
        if special == "fifo-rig":
            os.mkfifo(rig)
        elif special == "device-rig":
            rig = "/dev/zero"
        elif special == "huge-rig":
            rig.write_bytes(b"name: x\n" + b"#" * 10_000_000 + b"\n")
        else:
            raw = case.rig_text if isinstance(case.rig_text, bytes) else str(case.rig_text).encode()
            rig.write_bytes(raw)
    return preset, rig


def simulate(rig: object) -> None:
    """A few cycles of the accepted rig's simulator: finite, no exception."""
    backend = SimBackend(rig)
    backend.open()
    backend.enable()
    sensors = Sensors()
    for _ in range(3):
        backend.write(0.01, 0.0)
        backend.read(sensors)
    backend.close()
    if not (math.isfinite(sensors.motor_velocity_rad_s) and math.isfinite(sensors.load_position_rad)):
        raise AssertionError("the accepted rig simulates to a non-finite state")


def run_case(case: Case, folder: Path) -> tuple[str, str]:
    """(outcome, detail) of one case; outcome refused | accepted | traceback | hang."""
    for child in folder.iterdir():
        shutil.rmtree(child) if child.is_dir() and not child.is_symlink() else child.unlink()
    preset, rig = prepare(case, folder)
    previous = signal.signal(signal.SIGALRM, _alarm)
    signal.setitimer(signal.ITIMER_REAL, CASE_TIMEOUT_S)
    try:
        experiment = load_preset(preset, rig, tuple(case.overrides))
        if experiment.rig.backend == "sim":
            simulate(experiment.rig)
        return "accepted", ""
    except CaseTimeout:
        return "hang", f"over {CASE_TIMEOUT_S:g} s"
    except ConfigError as exc:
        unnamed = [line for line in exc.problems if not _names_a_place(line)]
        return ("traceback", f"ConfigError line naming no place: {unnamed[0]!r}"[:300]) if unnamed else ("refused", "")
    except Exception as exc:  # noqa: BLE001 - what the fuzzer looks for
        where = traceback.extract_tb(exc.__traceback__)[-1]
        return "traceback", f"{type(exc).__name__} at {Path(where.filename).name}:{where.lineno}: {str(exc)[:200]}"
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)


def _names_a_place(line: str) -> bool:
    return bool(line) and (".yaml" in line or "--set" in line or "--rig" in line or "/dev/" in line)


@dataclass
class Report:
    counts: dict[str, int] = field(default_factory=dict)
    findings: dict[str, list[int]] = field(default_factory=dict)  # detail -> seeds
    seconds: float = 0.0

    @property
    def failures(self) -> int:
        return self.counts.get("traceback", 0) + self.counts.get("hang", 0)

    def text(self) -> str:
        lines = [f"{sum(self.counts.values())} cases in {self.seconds:.0f} s: "
                 + ", ".join(f"{k} {v}" for k, v in sorted(self.counts.items()))]
        for detail, seeds in self.findings.items():
            lines.append(f"  {len(seeds)} x {detail}  (seeds {', '.join(map(str, seeds[:5]))})")
        return "\n".join(lines)


def fuzz(cases: int, seed: int, on_case: Callable[[int, str], None] | None = None) -> Report:
    """Run `cases` cases from seeds seed, seed+1, ...; the report of their outcomes."""
    mutator, report, started = Mutator(), Report(), time.monotonic()
    with tempfile.TemporaryDirectory(prefix="motionbench-fuzz-") as scratch:
        folder = Path(scratch)
        for n in range(seed, seed + cases):
            outcome, detail = run_case(mutator.case(n), folder)
            report.counts[outcome] = report.counts.get(outcome, 0) + 1
            if outcome in ("traceback", "hang"):
                report.findings.setdefault(f"{outcome}: {detail}", []).append(n)
            if on_case is not None:
                on_case(n, outcome)
    report.seconds = time.monotonic() - started
    return report


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", type=int, default=2000)
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--only", type=int, help="replay the case of this seed and print it")
    args = parser.parse_args()
    if args.only is not None:
        case = Mutator().case(args.only)
        print(f"case {args.only}: {case.how} {case.special or ''} overrides={[o[:80] for o in case.overrides]}")
        with tempfile.TemporaryDirectory() as scratch:
            print(run_case(case, Path(scratch)))
        return 0
    report = fuzz(args.cases, args.seed)
    print(report.text())
    return 1 if report.failures else 0


if __name__ == "__main__":
    sys.exit(main())
