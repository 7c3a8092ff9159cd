"""A run and what it leaves behind: its record (the loop's account, the rows on disk, the
summary once computed), where it records (never over an existing file, into a private
folder), what the recording carries about it (preset, rig, code, parameters), and the
checks a start passes before anything moves."""

from __future__ import annotations

import os
import subprocess
import threading
from concurrent.futures import Future
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import runtime
from runtime.channels import CHANNELS
from runtime.config.load import Experiment
from runtime.config.schema import Rig
from runtime.errors import CommandRefused
from runtime.livestatus import LiveStatus
from runtime.rowstore import RowStore
from runtime.telemetry.forwarder import Forwarder
from runtime.telemetry.private_files import make_private_folders

if TYPE_CHECKING:
    import numpy as np


@dataclass
class RunRecord:
    """What a run left behind: the loop's account and its recorded rows (on disk)."""

    experiment: Experiment
    save_path: Path | None
    info: dict[str, Any] = field(default_factory=dict)
    rows: RowStore = field(default_factory=lambda: RowStore(CHANNELS))
    ended: threading.Event = field(default_factory=threading.Event)
    live: LiveStatus | None = None  # decimated view for consoles (runtime.livestatus)
    notes: list[str] = field(default_factory=list)  # what the runtime chose for the run (a new save name)
    end_info: dict[str, Any] | None = field(default=None, repr=False)  # the loop's account, once it came
    forwarder: Forwarder | None = field(default=None, repr=False)
    finishing: bool = field(default=False, repr=False)  # claimed by the one thread that ends it
    result: dict[str, Any] | None = field(default=None, repr=False)  # the run's summary, once computed
    result_job: Future[Any] | None = field(default=None, repr=False)  # computing it, in the design worker

    def signals(self) -> dict[str, np.ndarray]:
        """Every channel's column (read-only, backed by the run's row file)."""
        return self.rows.signals()


def check_save_folder(save_path: Path | None) -> None:
    """Refuse, before anything starts, a recording whose folder cannot be written."""
    if save_path is None:
        return
    folder = save_path.parent
    try:
        make_private_folders(folder)  # 0700: recordings are the operator's alone
    except OSError as exc:
        raise CommandRefused(f"save {save_path}: cannot create its folder ({exc.strerror})") from None
    if not folder.is_dir():  # a file (or a link to one) of the folder's name is in the way
        raise CommandRefused(f"save {save_path}: cannot create its folder: {folder} is a file, not a folder")
    if not os.access(folder, os.W_OK | os.X_OK):
        raise CommandRefused(f"save {save_path}: the folder {folder} is not writable")


def other_plant_refusal(experiment: Experiment, rig: Rig) -> str:
    """Why a run on another simulated plant than the one this runtime simulates is refused:
    the loop process built its simulator from the rig at launch, so the run would move that
    plant while its summary and predictions spoke of the other one."""
    ours, theirs = rig.plant.model_dump(), experiment.rig.plant.model_dump()
    fields = ", ".join(f"plant.{k} {theirs[k]!r} (this runtime: {ours[k]!r})" for k in ours if ours[k] != theirs[k])
    return (f"{experiment.preset.name}: this runtime simulates the plant of rig {rig.name} as it was started, "
            f"and the run asks for another one ({fields}); a rig.plant override needs a bench of its own: "
            f"`motionbench run {experiment.preset.name} --set rig.plant.FIELD=value` starts one, or serve a rig "
            "file that holds that plant")


def unused_save_path(save_path: Path | None, notes: list[str]) -> Path | None:
    """`save_path`, or when a file is there already the first free `<stem>-<n><suffix>`
    beside it: an existing recording is never overwritten (a note says which name)."""
    if save_path is None or not save_path.exists():
        return save_path
    for n in range(2, 10_000):
        candidate = save_path.with_name(f"{save_path.stem}-{n}{save_path.suffix}")
        if not candidate.exists():
            notes.append(f"{save_path} exists; recording to {candidate} instead")
            return candidate
    raise CommandRefused(f"{save_path} and its numbered variants exist; give another save path")


def recording_properties(exp: Experiment) -> dict[str, dict[str, str]]:
    """What the recording carries about its run (DESIGN section 6)."""
    parameters = {path: str(value) for path, value in exp.overrides}
    return {"preset": {"name": exp.preset.name, "file": str(exp.preset_path), "yaml": exp.preset_text},
            "rig": {"name": exp.rig.name, "file": str(exp.rig_path), "yaml": exp.rig_text},
            "code": {"version": runtime.__version__, "commit": _git_commit()},
            "parameters": {"values": exp.preset.model_dump_json(), **parameters}}


def _git_commit() -> str:
    root = Path(runtime.__file__).resolve().parents[1]
    try:
        out = subprocess.run(["git", "-C", str(root), "rev-parse", "--short", "HEAD"],
                             capture_output=True, text=True, timeout=2)
        return out.stdout.strip() or "unknown"
    except (OSError, subprocess.SubprocessError):
        return "unknown"
