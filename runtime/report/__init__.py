"""A lab report of one or more recordings (issue 15): one self-contained HTML page.

* `content` — the numbers of one run, rebuilt from its recording (preset, rig, metrics, lesson)
* `figures` — matplotlib figures as inline PNGs (signals, lesson, FRF)
* `page` — the HTML

Recordings of the same preset share a section, their plots overlaid; each other preset
gets its own section. `--pdf` prints the page with a headless Chromium when one is installed.
"""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

from runtime.errors import RecordingError
from runtime.report.content import analyse, labels
from runtime.report.page import page, preset_section

CHROMIUM_NAMES = ("chromium", "chromium-browser", "google-chrome", "chrome")


def render_report(recordings: list[Path]) -> str:
    """The report's HTML for these recordings (read with rerun's dataframe API).

    Raises:
        RecordingError: a recording is missing, truncated or not an .rrd.
    """
    from runtime.telemetry.dataframe import load_run

    runs = [load_run(path) for path in recordings]
    reports = [analyse(run, label) for run, label in zip(runs, labels(runs), strict=True)]
    groups: dict[str, list] = {}
    for report in reports:
        groups.setdefault(report.run.preset_name, []).append(report)
    title = "Lab report: " + ", ".join(groups)
    return page([preset_section(group) for group in groups.values()], title)


def find_chromium() -> str | None:
    return next((found for name in CHROMIUM_NAMES if (found := shutil.which(name))), None)


def chromium_command(chromium: str, page_path: Path, *, pdf: Path | None = None,
                     screenshot: Path | None = None, size: tuple[int, int] = (1100, 3000)) -> list[str]:
    """Headless Chromium on the local page with every host name unresolvable, so that
    nothing the page might ask for can leave the machine."""
    command = [chromium, "--headless", "--no-sandbox", "--disable-gpu", "--no-first-run",
               "--host-resolver-rules=MAP * ~NOTFOUND", "--disable-background-networking",
               f"--window-size={size[0]},{size[1]}"]
    if pdf is not None:
        command += ["--no-pdf-header-footer", f"--print-to-pdf={pdf}"]
    if screenshot is not None:
        command.append(f"--screenshot={screenshot}")
    return [*command, page_path.resolve().as_uri()]


def write_report(recordings: list[Path], out: Path, pdf: Path | None = None) -> list[Path]:
    """Write the HTML (and with `pdf` a PDF of it); returns the files written.

    Raises:
        RecordingError: a bad recording, a missing folder, or no Chromium for the PDF.
    """
    if not out.parent.is_dir():
        raise RecordingError(f"--out {out}: the folder {out.parent} does not exist")
    out.write_text(render_report(recordings), encoding="utf-8")
    if pdf is None:
        return [out]
    chromium = find_chromium()
    if chromium is None:
        raise RecordingError(f"--pdf {pdf}: needs Chromium ({', '.join(CHROMIUM_NAMES)}); the HTML is in {out}")
    result = subprocess.run(chromium_command(chromium, out, pdf=pdf), capture_output=True, text=True, timeout=180)
    if result.returncode != 0 or not pdf.exists():
        raise RecordingError(f"--pdf {pdf}: chromium failed: {result.stderr.strip()[-300:]}")
    return [out, pdf]
