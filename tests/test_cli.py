"""The ``modalctl`` command line: design files, errors, usage.

The full ``modalctl reproduce`` run (in process and through the installed
console script) is checked in test_report.py.
"""

from pathlib import Path

import control
import pytest

from modalctl import cli

ROOT = Path(__file__).resolve().parents[1]
SIX_STORY = ROOT / "docs" / "six_story.toml"


def test_design_prints_gains_spillover_and_closed_loop_and_writes_a_report(
        tmp_path, capsys):
    assert cli.main(["design", str(SIX_STORY), "--out", str(tmp_path), "--quiet"]) == 0
    captured = capsys.readouterr()
    out = captured.out
    # MIMSC of Example 2: s1 = 8730.4 N/m (paper 8725), G1[0] = 1158.9 N/m
    assert "8730.4" in out and "1158.9" in out
    assert "SpilloverReport(IMSC" in out and "SpilloverReport(MIMSC" in out
    assert "ModalDampingTable('MIMSC closed loop')" in out
    assert "H2Table" in out and "u[5]" in out
    assert str(tmp_path / "report.html") in out
    assert captured.err == "", "--quiet prints no progress"
    md = (tmp_path / "report.md").read_text()
    assert "MIMSC modal gains" in md and "8730" in md
    figures = sorted((tmp_path / "figures").iterdir())
    assert [p.name for p in figures] == ["design_bode.png", "design_pole_zero.png"]
    assert all(p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" for p in figures)


def test_design_warns_when_spillover_remains(tmp_path, capsys):
    text = SIX_STORY.read_text().replace('layout = "floors"         # a force at every floor (D = I)',
                                         'layout = "floors"\nlocations = [0, 2, 5]')
    path = tmp_path / "three.toml"
    path.write_text(text)
    assert cli.main(["design", str(path)]) == 0
    err = capsys.readouterr().err
    assert "warning: MIMSC cannot eliminate spillover" in err


def test_invalid_design_file_exits_1_with_the_message(tmp_path, capsys):
    path = tmp_path / "MODEL.toml"
    path.write_text(SIX_STORY.read_text().replace("R1 = 0.1 ", "R1 = -1 "))
    assert cli.main(["design", str(path)]) == 1
    err = capsys.readouterr().err
    assert f"modalctl design: error: {path}: [design] R1 must be > 0, got -1" in err


def test_missing_design_file_exits_1(tmp_path, capsys):
    assert cli.main(["design", str(tmp_path / "absent.toml")]) == 1
    assert "design file not found" in capsys.readouterr().err


def test_record_options_need_a_record(tmp_path, capsys):
    assert cli.main(["reproduce", "--out", str(tmp_path), "--record-dt", "0.01"]) == 1
    assert "--record-dt and --record-units need --record FILE" in capsys.readouterr().err


def test_unreadable_record_exits_1(tmp_path, capsys):
    bad = tmp_path / "bad.txt"
    bad.write_text("not a record\n")
    assert cli.main(["reproduce", "--out", str(tmp_path), "--record", str(bad),
                     "--quiet"]) == 1
    assert "modalctl reproduce: error:" in capsys.readouterr().err


def test_no_command_prints_usage(capsys):
    assert cli.main([]) == 2
    assert "reproduce" in capsys.readouterr().err


def test_unknown_option_is_a_usage_error():
    with pytest.raises(SystemExit) as info:
        cli.main(["reproduce", "--colour"])
    assert info.value.code == 2


def test_version_lists_the_libraries(capsys):
    assert cli.main(["--version"]) == 0
    out = capsys.readouterr().out
    assert f"python-control {control.__version__}" in out
    for name in ("modalctl", "numpy", "scipy", "slycot", "matplotlib"):
        assert name in out
