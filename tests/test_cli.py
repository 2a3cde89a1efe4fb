"""The ``modalctl`` command line: design files, errors, usage.

The full ``modalctl reproduce`` run (in process and through the installed
console script) is checked in test_report.py.
"""

import os
import re
import sys
import warnings
from pathlib import Path

import control
import matplotlib
import pytest

import modalctl as mc
from modalctl import SpilloverWarning, StabilityWarning, cli

ROOT = Path(__file__).resolve().parents[1]
SIX_STORY = ROOT / "docs" / "six_story.toml"


def test_design_prints_gains_spillover_and_closed_loop_and_writes_a_report(
        tmp_path, capsys):
    # a report.md of the user's (overwritten with --force) and a plot of the
    # user's in figures/ (never touched)
    (tmp_path / "report.md").write_text("my own notes")
    (tmp_path / "figures").mkdir()
    (tmp_path / "figures" / "mine.png").write_bytes(b"user's plot")
    assert cli.main(["design", str(SIX_STORY), "--out", str(tmp_path), "--quiet",
                     "--force"]) == 0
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
    assert (tmp_path / "figures" / "mine.png").read_bytes() == b"user's plot"
    figures = sorted(p for p in (tmp_path / "figures").iterdir() if p.name != "mine.png")
    assert [re.sub(r"-[0-9a-f]{12}\.png$", "", p.name) for p in figures] == [
        "design_bode", "design_pole_zero"]
    assert all(p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" for p in figures)


def test_design_changes_no_process_state_and_lets_warnings_through(
        tmp_path, monkeypatch):
    """No backend switch, no warnings filter touched (thread-safety); the
    SpilloverWarning goes through Python's normal warning mechanism."""
    text = SIX_STORY.read_text().replace('layout = "floors"         # a force at every floor (D = I)',
                                         'layout = "floors"\nlocations = [0, 2, 5]')
    path = tmp_path / "three.toml"
    path.write_text(text)
    callers = []
    real_cw, real_sf = warnings.catch_warnings, warnings.simplefilter

    class SpyCatch(real_cw):
        def __init__(self, *args, **kwargs):
            callers.append(sys._getframe(1).f_globals.get("__name__"))
            super().__init__(*args, **kwargs)

    def spy_simplefilter(*args, **kwargs):
        callers.append(sys._getframe(1).f_globals.get("__name__"))
        return real_sf(*args, **kwargs)

    def no_backend_switch(*args, **kwargs):
        raise AssertionError("modalctl.cli switched the matplotlib backend")
    backend = matplotlib.get_backend()
    monkeypatch.setattr(matplotlib, "use", no_backend_switch)
    with pytest.warns(SpilloverWarning, match="MIMSC cannot eliminate spillover"):
        filters = list(warnings.filters)
        monkeypatch.setattr(warnings, "catch_warnings", SpyCatch)
        monkeypatch.setattr(warnings, "simplefilter", spy_simplefilter)
        assert cli.main(["design", str(path)]) == 0
        monkeypatch.setattr(warnings, "catch_warnings", real_cw)
        monkeypatch.setattr(warnings, "simplefilter", real_sf)
        assert warnings.filters == filters
    assert not [c for c in callers if c == "modalctl.cli" or str(c).startswith("modalctl.paper.")]
    assert matplotlib.get_backend() == backend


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


def test_a_text_record_error_names_the_command_options(tmp_path, capsys):
    one = tmp_path / "one.txt"
    one.write_text("0.1\n0.2\n0.3\n")
    out = str(tmp_path / "out")
    assert cli.main(["reproduce", "--out", out, "--record", str(one), "--quiet"]) == 1
    err = capsys.readouterr().err
    assert "--record-units" in err and "units=" not in err, err
    assert cli.main(["reproduce", "--out", out, "--record", str(one),
                     "--record-units", "g", "--quiet"]) == 1
    err = capsys.readouterr().err
    assert "--record-dt" in err and "dt=" not in err, err


def test_a_foreign_report_in_the_folder_exits_2_naming_it(tmp_path, capsys):
    (tmp_path / "report.html").write_text("<p>my page</p>")
    assert cli.main(["reproduce", "--out", str(tmp_path), "--seeds", "1",
                     "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"modalctl reproduce: error: {tmp_path / 'report.html'} "
                          f"exists and was not written by modalctl")
    assert "--force" in err and err.count("\n") == 1
    assert (tmp_path / "report.html").read_text() == "<p>my page</p>"


def test_a_locked_folder_exits_2_naming_the_holder(tmp_path, capsys):
    # internal: OutputDir's lock is held here to make the CLI meet a locked folder
    from modalctl.io.output import OutputDir
    with OutputDir(tmp_path):
        assert cli.main(["reproduce", "--out", str(tmp_path), "--seeds", "1",
                         "--quiet"]) == 2
    err = capsys.readouterr().err
    assert f"is in use by another modalctl run (pid {os.getpid()} on " in err


def test_ctrl_c_prints_one_line_and_exits_130(tmp_path, capsys, monkeypatch):
    # internal: report.reproduce is patched to interrupt the CLI's run
    from modalctl.paper import report

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt
    monkeypatch.setattr(report, "reproduce", interrupted)
    assert cli.main(["reproduce", "--out", str(tmp_path), "--quiet"]) == 130
    captured = capsys.readouterr()
    assert captured.err == "modalctl reproduce: interrupted\n"
    assert captured.out == ""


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


def test_design_refuses_a_foreign_report_before_designing(tmp_path, capsys):
    (tmp_path / "report.md").write_text("# notes")
    assert cli.main(["design", str(SIX_STORY), "--out", str(tmp_path), "--quiet"]) == 2
    captured = capsys.readouterr()
    assert captured.out == ""                      # nothing designed or printed
    assert f"{tmp_path / 'report.md'} exists and was not written by modalctl" in captured.err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["report.md"]


def test_design_of_a_large_model_evaluates_the_bounded_number_of_modes(tmp_path, capsys):
    """300 floors with [evaluation] modes = 12: every analysis covers 12 modes."""
    text = SIX_STORY.read_text()
    text = text.replace("floors = 6", "floors = 300").replace(
        "ratios = [0.01, 0.015, 0.02, 0.025, 0.03, 0.035]", "ratios = [0.02]")
    assert "floors = 300" in text and "ratios = [0.02]" in text
    model = tmp_path / "tall.toml"
    model.write_text(text + "\n[evaluation]\nmodes = 12\n")
    assert cli.main(["design", str(model), "--out", str(tmp_path / "rep"),
                     "--quiet"]) == 0
    out = capsys.readouterr().out
    assert "evaluation: the first 12 of 300 modes" in out
    assert "ModalModel(12 of 300 modes" in out
    for kind in ("IMSC", "MIMSC"):
        spill = out.split(f"SpilloverReport({kind}")[1].split("ModalController(")[0]
        rows = re.findall(r"^\s+(\d+) ", spill.split("ModalDampingTable")[0], re.M)
        assert [int(r) for r in rows] == list(range(1, 12))  # the uncontrolled ones
        table = out.split(f"ModalDampingTable('{kind} closed loop')")[1]
        table = table.split("ModalController(")[0].split("H2Table")[0]
        modes = re.findall(r"^\s+(\d+)\s+(?:yes|no)\b", table, re.M)
        assert [int(m) for m in modes] == list(range(12))
    assert "H2Table" in out
    # the report covers the same 12 modes
    md = (tmp_path / "rep" / "report.md").read_text()
    assert "The analysis covers the first 12 of the 300 modes" in md
    assert "Not computed: the check solves the full 600-state loop" in md
    assert "Only the first 12 of the 300 modes are evaluated: the norms leave out" in md
    for kind in ("IMSC", "MIMSC"):
        assert len(re.findall(rf"^\| {kind} \| \d+ \|", md, re.M)) == 11, kind
        damping = md.split(f"closed-loop modes with {kind}")[1].split("\n\n")[1]
        assert len(re.findall(r"^\| \d+ \| (?:yes|no) \|", damping, re.M)) == 12


# ---------------------------------------------------------------------------
# output feedback: [sensors] and [estimator]

def _verdict(out: str, kind: str) -> str:
    """The output-feedback verdict block of one design."""
    block = out.split(f"output feedback ({kind} with a ")[1]
    return block.split("\n\n")[0]


def test_design_prints_the_output_feedback_verdict(capsys):
    assert cli.main(["design", str(SIX_STORY)]) == 0
    out = capsys.readouterr().out
    for kind in ("IMSC", "MIMSC"):
        v = _verdict(out, kind)
        assert v.startswith("Kalman filter of modes [0] from 3 sensors a[1], a[3], a[5]")
        assert re.search(r"estimator error poles: -\S+\+\S+j \(\S+ rad/s, \S+ %\)", v), v
        assert re.search(r"observation spillover \|\|L C_u\|\| = \S+", v), v
        assert re.search(r"closed loop on the full 6-DOF structure \(14 states\): "
                         r"stable, largest real part -\S+ 1/s", v), v
        # printed after the design's closed-loop modes, before the next design
        assert out.index(f"ModalDampingTable('{kind} closed loop')") < \
            out.index(f"output feedback ({kind} with")


def _ten_story(tmp_path, body: str) -> Path:
    masses = [4.0e5, 4.6e5, 3.6e5, 2.7e5, 2.6e5, 3.0e5, 2.9e5, 2.0e5, 1.5e5, 1.7e5]
    path = tmp_path / "ten.toml"
    path.write_text(f"""format_version = 2
[structure]
masses = {masses}
stiffnesses = 3e8
[damping]
ratios = 0.02
[design]
method = "both"
modes = 2
Q = [100.0, 1.0]
R = 1e-6
Q1 = 100.0
Q2 = 100.0
R1 = 0.1
{body}""")
    return path


def test_imsc_destabilised_by_spillover_is_reported_unstable(tmp_path, capsys):
    # non-uniform masses, a force at every floor, accelerometers at three
    # floors: IMSC's control spillover with the filter's observation
    # spillover destabilises the loop; MIMSC (no control spillover) does not
    model = _ten_story(tmp_path, '[sensors]\nchannels = ["a[3]", "a[6]", "a[9]"]\n'
                                 'noise = 1e-6\n[estimator]\nprocess_noise = 1e-3\n')
    with pytest.warns(StabilityWarning, match="IMSC closed loop with the Kalman filter "
                                              "is not asymptotically stable"):
        assert cli.main(["design", str(model)]) == 0
    out = capsys.readouterr().out
    imsc = _verdict(out, "IMSC")
    assert re.search(r"closed loop on the full 10-DOF structure \(24 states\): UNSTABLE, "
                     r"pole at \S+ rad/s \(control and observation spillover\)", imsc), imsc
    assert "stable, largest real part -" in _verdict(out, "MIMSC")


def test_modal_filter_verdict(tmp_path, capsys):
    model = _ten_story(tmp_path, '[sensors]\nchannels = ["z[9]", "z[4]", "v[9]", "v[4]"]\n'
                                 'noise = 0.0\n[estimator]\nkind = "modal-filter"\n')
    assert cli.main(["design", str(model)]) == 0
    v = _verdict(capsys.readouterr().out, "MIMSC")
    assert v.startswith("modal filter of modes [0, 1] from 4 sensors")
    assert re.search(r"estimator: static \(no error poles\), condition number \S+", v), v
    assert re.search(r"observation spillover \|\|F C_u\|\| = \S+", v), v
    assert "closed loop on the full 10-DOF structure (20 states): " in v


def test_verdict_on_fewer_evaluation_modes_says_so(tmp_path, capsys):
    model = tmp_path / "six.toml"
    model.write_text(SIX_STORY.read_text() + "\n[evaluation]\nmodes = 3\n")
    assert cli.main(["design", str(model)]) == 0
    v = _verdict(capsys.readouterr().out, "MIMSC")
    assert "closed loop on the first 3 of 6 modes (modal model; the other modes and " \
           "modal damping coupling neglected) (8 states): stable" in v, v


def test_invalid_sensors_exit_1_naming_table_and_key(tmp_path, capsys):
    model = tmp_path / "MODEL.toml"
    model.write_text(SIX_STORY.read_text().replace('"a[5]"]', '"a[6]"]'))
    assert cli.main(["design", str(model)]) == 1
    err = capsys.readouterr().err
    assert f"modalctl design: error: {model}: [sensors] channels entry 2: sensor " \
           f"channel 'a[6]': index 6 is out of range 0..5" in err


# [implementation]: the loop with actuators, delay, sampling and force limits

def _implemented(tmp_path, body: str) -> Path:
    path = tmp_path / "implemented.toml"
    path.write_text(SIX_STORY.read_text() + "\n[implementation]\n" + body)
    return path


def test_design_prints_the_implemented_loops_stability(tmp_path, capsys):
    path = _implemented(tmp_path, "actuator_tau = 0.01\ndelay = 0.005\n"
                                  "force_limit = 5e5\n")
    assert cli.main(["design", str(path)]) == 0
    out = capsys.readouterr().out
    for kind in ("IMSC", "MIMSC"):
        head = (f"implementation ({kind} with its Kalman filter; first-order actuators "
                f"tau = 0.01 s, delay 0.005 s, force limits 500000 N), ")
        assert head in out, out
        block = out.split(head)[1].split("\n\n")[0]
        assert "(delay by Pade order 5; without the force limits: the linear loop)" \
            in block
        assert re.search(r"\n  stable, largest real part -\S+ 1/s", block), block
        # after the design's output-feedback verdict
        assert out.index(f"output feedback ({kind} with") < out.index(head)


def test_design_without_implementation_prints_no_implementation(capsys):
    assert cli.main(["design", str(SIX_STORY)]) == 0
    assert "implementation (" not in capsys.readouterr().out


def test_design_reports_an_unstable_implementation(tmp_path, capsys):
    # a 0.3 s delay is far beyond the loop's delay margin
    path = _implemented(tmp_path, "delay = 0.3\npade_order = 8\n")
    with pytest.warns(StabilityWarning, match="with its delay"):
        assert cli.main(["design", str(path)]) == 0
    out = capsys.readouterr().out
    assert re.search(r"implementation \(IMSC with its Kalman filter; delay 0.3 s\), "
                     r"\d+ poles \(delay by Pade order 8\):\n  UNSTABLE, pole at ",
                     out), out


def test_design_sampled_implementation_and_its_errors(tmp_path, capsys):
    # the Kalman filter's error poles lie at 220 rad/s: 0.3 ms gives more than 10 samples per period of the fastest pole
    path = _implemented(tmp_path, "sample_time = 0.0003\ncomputation_delay = true\n")
    assert cli.main(["design", str(path)]) == 0
    out = capsys.readouterr().out
    assert "sampled every 0.0003 s with one sample of computation delay), " in out
    assert "poles s = ln(z) / h of the discrete equivalent" in out
    bad = _implemented(tmp_path, "sample_time = 0.01\n")
    assert cli.main(["design", str(bad)]) == 1
    err = capsys.readouterr().err
    assert f"{bad}: [implementation] the IMSC loop cannot be built" in err


def test_design_prints_the_margins_of_the_implemented_loop(tmp_path, capsys):
    path = _implemented(tmp_path, "actuator_tau = 0.01\ndelay = 0.005\n")
    assert cli.main(["design", str(path)]) == 0
    out = capsys.readouterr().out
    design = mc.load_design_file(path)
    c = design.design()["MIMSC"]
    kf = design.estimators()["MIMSC"]
    L = mc.loop_transfer(c.structure, c, estimator=kf, **design.closed_loop_options())
    dm, tau = mc.disk_margins(L), mc.delay_margin(L)
    assert (f"  MIMSC margins: disk margin {dm.disk_margin:.3g} (gain +-"
            f"{dm.gain_margin:.3g} dB, phase +-{dm.phase_margin:.3g} deg at "
            f"{dm.frequency:.4g} rad/s, all channels at once)") in out, out
    assert f"  MIMSC delay margin: {tau.delay:.4g} s more delay at every actuator" in out


def test_margins_of_a_force_limited_loop_are_of_the_unsaturated_loop(tmp_path, capsys):
    path = _implemented(tmp_path, "actuator_tau = 0.01\nforce_limit = 5e5\n")
    assert cli.main(["design", str(path)]) == 0
    out = capsys.readouterr().out
    assert "  MIMSC margins (of the unsaturated loop): disk margin " in out
    assert "  IMSC delay margin (of the unsaturated loop): " in out
