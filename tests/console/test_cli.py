"""`motionbench console` as a subcommand of the `motionbench` script: its errors are
one line each, with the code, and nothing starts."""

from __future__ import annotations

from pathlib import Path

import pytest

from runtime.cli import main


def test_attach_to_nothing_says_so_and_starts_nothing(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    sock = tmp_path / "none.sock"
    assert main(["console", "--attach", str(sock)]) == 1
    err = capsys.readouterr().err
    assert f"no runtime answers at {sock}" in err and "Traceback" not in err
    assert not sock.exists()


def test_a_bad_override_is_refused_before_anything_starts(tmp_path: Path, capsys: pytest.CaptureFixture,
                                                          monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("MOTIONBENCH_SOCKET", str(tmp_path / "rt.sock"))
    assert main(["console", "--set", "duration_s"]) == 2
    assert "expected PATH=VALUE" in capsys.readouterr().err
    assert not (tmp_path / "rt.sock").exists()


def test_console_is_listed_in_the_help(capsys: pytest.CaptureFixture) -> None:
    with pytest.raises(SystemExit):
        main(["console", "--help"])
    out = capsys.readouterr().out
    assert "--attach SOCKET" in out and "--rig RIG" in out
