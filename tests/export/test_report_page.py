"""`motionbench report`: the numbers equal the runs' own summaries, the page is
self-contained, and a real headless Chromium renders it with its figures and without
a single request leaving the page."""

from __future__ import annotations

import json
import re
import subprocess
from pathlib import Path

import numpy as np
import pytest

from runtime.report import chromium_command, find_chromium
from runtime.report.content import analyse, labels
from runtime.telemetry.dataframe import load_run
from tests.export.recordings import motionbench

# matplotlib's first two cycle colours: the first and the second recording's lines and bars
C0_BLUE, C1_ORANGE = (31, 119, 180), (255, 127, 14)


@pytest.fixture(scope="module")
def notch_report(notch_pair, tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("report") / "lab5.html"
    result = motionbench("report", notch_pair[0][0], notch_pair[1][0], "--out", out)
    assert result.returncode == 0, result.stderr
    return out


def test_report_numbers_are_the_runs_summaries(notch_pair) -> None:
    runs = [load_run(path) for path, _ in notch_pair]
    for run, label, (_, summary) in zip(runs, labels(runs), notch_pair, strict=True):
        report = analyse(run, label)
        assert report.problems == []
        assert report.overrides == summary["overrides"] or report.overrides == {
            k: str(v) for k, v in summary["overrides"].items()}
        assert report.lesson.keys() == summary["lesson"].keys()
        for name, value in summary["lesson"].items():
            assert report.lesson[name] == pytest.approx(value, rel=1e-9), name
        for axis, metrics in summary["metrics"].items():
            for key, value in metrics.items():
                assert report.metrics[axis][key] == pytest.approx(value, rel=1e-9, nan_ok=True), (axis, key)


def test_the_page_is_self_contained(notch_report: Path) -> None:
    page = notch_report.read_text(encoding="utf-8")
    assert not re.search(r"https?://", page), "the page names a network URL"
    assert not re.search(r"<(script|link|iframe|object|embed)\b", page, re.I)
    sources = re.findall(r"""(?:src|href)\s*=\s*["']([^"']*)["']""", page, re.I)
    assert sources and all(s.startswith("data:image/png;base64,") for s in sources), sources
    assert "url(" not in page and "@import" not in page


def test_the_page_holds_what_a_lab_hands_in(notch_report: Path, notch_pair) -> None:
    page = notch_report.read_text(encoding="utf-8")
    assert "<h2>notch-prefilter</h2>" in page
    assert "no-notch (prefilter=None)" in page  # the second run, by its --set
    assert "<code>prefilter</code>" in page  # the changed parameter
    for name in notch_pair[0][1]["lesson"]:
        assert f"<code>{name}</code>" in page
    assert "predicted (model)" in page and "measured" in page
    assert "rise time [s]" in page and "Events: notch" in page and "start: notch-prefilter" in page
    assert page.count('<img src="data:image/png;base64,') >= 6  # lesson, its two signals, four default plots


def _netlog_page_requests(netlog: Path) -> list[str]:
    """URLs the page itself asked the network for (its frame is a file:// page; Chromium's
    own background requests carry no such site)."""
    log = json.loads(netlog.read_text(encoding="utf-8"))
    names = {v: k for k, v in log["constants"]["logEventTypes"].items()}
    return [e["params"].get("url", "?") for e in log["events"]
            if names.get(e["type"]) == "URL_REQUEST_START_JOB"
            and "file://" in str(e.get("params", {}).get("network_isolation_key", ""))]


def _render(chromium: str, page: Path, shot: Path, netlog: Path) -> None:
    command = chromium_command(chromium, page, screenshot=shot, size=(1100, 2400))
    command.insert(-1, f"--log-net-log={netlog}")
    result = subprocess.run(command, capture_output=True, text=True, timeout=180)
    assert result.returncode == 0 and shot.is_file(), result.stderr[-2000:]


def _pixels_near(image: np.ndarray, rgb: tuple[int, int, int]) -> int:
    return int(np.sum(np.all(np.abs(image[:, :, :3].astype(int) - rgb) <= 12, axis=2)))


@pytest.mark.skipif(find_chromium() is None, reason="no chromium here (Debian package `chromium`; .ci/run installs it)")
def test_chromium_renders_the_figures_and_nothing_leaves_the_page(notch_report: Path, tmp_path: Path) -> None:
    from PIL import Image

    chromium = find_chromium()
    shot, netlog = tmp_path / "report.png", tmp_path / "net.json"
    _render(chromium, notch_report, shot, netlog)
    image = np.asarray(Image.open(shot).convert("RGB"))
    assert _pixels_near(image, C0_BLUE) > 2000 and _pixels_near(image, C1_ORANGE) > 2000  # both runs drawn
    assert _netlog_page_requests(netlog) == []
    # the same check sees a page that does reach out, and a page without figures has no plot colours
    control = tmp_path / "control.html"
    control.write_text('<html><body><img src="http://motionbench.invalid/x.png"></body></html>', encoding="utf-8")
    _render(chromium, control, tmp_path / "control.png", tmp_path / "control.json")
    assert _netlog_page_requests(tmp_path / "control.json") == ["http://motionbench.invalid/x.png"]
    assert _pixels_near(np.asarray(Image.open(tmp_path / "control.png").convert("RGB")), C0_BLUE) == 0


@pytest.mark.slow
def test_identification_report_shows_the_frf_and_the_fitted_models(ident_run, tmp_path: Path) -> None:
    rrd, summary = ident_run
    out = tmp_path / "id.html"
    result = motionbench("report", rrd, "--out", out)
    assert result.returncode == 0, result.stderr
    page = out.read_text(encoding="utf-8")
    assert "Identification: ident" in page and 'alt="frequency response"' in page
    for name, fit in summary["identification"]["model_7"].items():
        assert f"<code>{name}</code>" in page and f"{fit['value']:.4g}" in page, name


@pytest.mark.skipif(find_chromium() is None, reason="no chromium here (Debian package `chromium`; .ci/run installs it)")
def test_pdf_is_printed_beside_the_page(notch_pair, tmp_path: Path) -> None:
    result = motionbench("report", notch_pair[0][0], "--out", tmp_path / "r.html", "--pdf", tmp_path / "r.pdf")
    assert result.returncode == 0, result.stderr
    assert (tmp_path / "r.pdf").read_bytes()[:5] == b"%PDF-"


def test_a_trip_is_shown_with_its_time_and_in_the_event_log(tripped_rrd, tmp_path: Path) -> None:
    rrd, summary = tripped_rrd
    out = tmp_path / "trip.html"
    result = motionbench("report", rrd, "--out", out)
    assert result.returncode == 0, result.stderr
    page = out.read_text(encoding="utf-8")
    trip = summary["trips"][0]
    assert f'<p class="trip">TRIP at t = {trip["time_s"]:.4f} s (cycle {trip["cycle"]})' in page
    assert trip["interlock"] in page and ">TRIPPED<" in page
    assert '<tr class="warn"><td class=num>' + str(trip["cycle"]) in page
