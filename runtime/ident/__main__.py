"""Identify again from a saved recording: `python -m runtime.ident RUN.rrd [--model FILE]`.

The recording carries the validated preset (with any --set values) and the rig's YAML
(DESIGN section 6), so a run made elsewhere, on the simulator or the EtherCAT rig, can be
estimated and fitted offline: FRF, both fits, model file and figure (next to the
recording unless --model says where), the summary section printed as JSON.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from runtime.config.load import Experiment, parse_yaml, validate
from runtime.config.schema import Preset, Rig
from runtime.errors import ConfigError, MotionbenchError
from runtime.ident.report import ANALYSIS_ERRORS, format_identification, run_identification


def experiment_of(recording) -> Experiment:
    """The preset and rig a recording was made with.

    Raises:
        ConfigError: the recording lacks them or they do not validate.
    """
    props = recording.properties
    try:
        preset_json, rig_text = props["parameters"]["values"], props["rig"]["yaml"]
    except KeyError:
        raise ConfigError([f"{recording.path}: the recording carries no preset and rig properties"]) from None
    source = f"{recording.path} (recorded preset)"
    preset = validate(Preset, json.loads(preset_json), source)
    rig = validate(Rig, parse_yaml(rig_text, f"{recording.path} (recorded rig)"), f"{recording.path} (recorded rig)")
    return Experiment(preset, rig, Path(props["preset"].get("file", "")), Path(props["rig"].get("file", "")),
                      props["preset"].get("yaml", ""), rig_text)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m runtime.ident", description=__doc__.splitlines()[0])
    parser.add_argument("recording", type=Path, help="a .rrd of an identification run")
    parser.add_argument("--model", type=Path, help="model file to write (default: next to the recording)")
    args = parser.parse_args(argv)
    from runtime.telemetry.readback import read_recording

    try:
        recording = read_recording(args.recording)
        experiment = experiment_of(recording)
        signals = dict(recording.signals)
        signals["cycle"] = recording.signal_cycles["motor.velocity_rad_s"].astype(float)
        model = args.model or args.recording.with_name(args.recording.stem + ".model.yaml")
        section = run_identification(experiment, signals, None, None, model)
    except ConfigError as exc:
        print("\n".join(exc.problems), file=sys.stderr)
        return 2
    except (*ANALYSIS_ERRORS, OSError) as exc:
        print(f"identification failed: {exc}", file=sys.stderr)
        return 1
    print(format_identification(section), file=sys.stderr)
    print(json.dumps(section, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
