"""``hil-bridge validate``: the table, the plots and the exit status, through the real CLI entry point."""

from __future__ import annotations

from pathlib import Path

import pytest

from hil_bridge.cli import main


def test_validate_passes_and_writes_plots(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                         monkeypatch: pytest.MonkeyPatch) -> None:
    import matplotlib.figure

    legends: list[list[str]] = []
    save = matplotlib.figure.Figure.savefig

    def spy(fig: matplotlib.figure.Figure, *a: object, **k: object) -> None:
        legends.append([t.get_text() for t in fig.axes[0].get_legend().get_texts()])
        save(fig, *a, **k)  # type: ignore[arg-type]

    monkeypatch.setattr(matplotlib.figure.Figure, "savefig", spy)
    monkeypatch.setenv("COLUMNS", "80")
    assert main(["validate", "--plots", str(tmp_path)]) == 0
    text = capsys.readouterr().out
    assert "all cases pass" in text
    assert "FAIL" not in text
    # the table fits 80 columns with one line per row (it used to wrap every check into two lines)
    lines = text.splitlines()
    assert max(len(line.rstrip()) for line in lines) <= 80
    assert sum(1 for line in lines if "°" in line and " ok " in line) == 6 * 2 * 2
    # the legend says in words what the dotted line is
    assert legends and all(lg == ["6dof", "kinematic", "end of the published 60 s run"] for lg in legends)
    for case in range(1, 7):
        png = tmp_path / f"case{case}.png"
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_validate_exits_1_when_a_case_fails(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    # a hull moment ten times Graver's fit (cm1 6.3 instead of 0.63) overpowers the pitch pendulum:
    # the battery cases no longer settle near the static pitch the criteria expect
    from sim_core.vehicles.profile import profile_path

    bad = tmp_path / "unstable.toml"
    bad.write_text(profile_path("choi2022-verification").read_text().replace("cm1 = 0.63", "cm1 = 6.3"))
    assert main(["validate", "--profile", str(bad)]) == 1
    out = capsys.readouterr().out
    assert "FAIL" in out and "all cases pass" not in out
