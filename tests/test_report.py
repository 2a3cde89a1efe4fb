"""The main job: `modalctl reproduce` writes a complete report; report helpers."""

import base64
import contextlib
import hashlib
import io
import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import control
import pytest

import modalctl
from modalctl import cli
# internal: the report's sections and helpers are tested below the facade
from modalctl.paper import document, report

ROOT = Path(__file__).resolve().parents[1]
PNG = b"\x89PNG\r\n\x1a\n"


def console_script() -> Path | None:
    """The installed ``modalctl`` command of this interpreter's environment."""
    path = Path(sys.executable).parent / "modalctl"
    return path if path.is_file() else None


@pytest.fixture(scope="module")
def reproduced(tmp_path_factory):
    """One run of the console command's main(), as a user would type it.

    The installed console script runs the same command at the same time in
    a subprocess (checked by `test_console_script_reproduce`), so the two
    runs share the wall-clock time.
    """
    out = tmp_path_factory.mktemp("report")
    script = console_script()
    proc = None
    if script is not None:
        sub_out = tmp_path_factory.mktemp("report_subprocess")
        proc = subprocess.Popen([str(script), "reproduce", "--out", str(sub_out),
                                 "--seeds", "1", "--quiet"], stdout=subprocess.PIPE,
                                stderr=subprocess.PIPE, text=True,
                                env={**os.environ, "MPLBACKEND": "Agg"})
    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        status = cli.main(["reproduce", "--out", str(out), "--seeds", "2"])
    assert status == 0, err.getvalue()
    md = (out / "report.md").read_text(encoding="utf-8")
    html = (out / "report.html").read_text(encoding="utf-8")
    sub = None
    if proc is not None:
        stdout, stderr = proc.communicate(timeout=300)
        sub = (sub_out, proc.returncode, stdout, stderr)
    return out, md, html, err.getvalue(), sub


def test_console_script_reproduce(reproduced):
    sub = reproduced[4]
    if sub is None:
        pytest.skip("the modalctl console script is not installed in this environment")
    out, status, stdout, stderr = sub
    assert status == 0, stderr
    assert stderr == "", "--quiet prints no progress"
    assert stdout.split() == [str(out / "report.md"), str(out / "report.html")]
    md = (out / "report.md").read_text(encoding="utf-8")
    assert row(md, "s_1 (N/m)")[1:3] == ["8725", "8730"]
    for rel in re.findall(r"\((figures/[^)]+\.png)\)", md):
        assert (out / rel).read_bytes()[:8] == PNG


def row(md: str, quantity: str) -> list[str]:
    """The cells of the markdown table row that starts with `quantity`."""
    for line in md.splitlines():
        if line.startswith(f"| {quantity} |"):
            return [c.strip() for c in line.strip("|").split("|")]
    raise AssertionError(f"no row {quantity!r} in report.md")


def test_report_files_and_figures(reproduced):
    out, md, html = reproduced[:3]
    figures = re.findall(r"!\[[^\]]*\]\((figures/[^)]+\.png)\)", md)
    assert len(figures) >= 11
    # content-hashed names: <name>-<12 hex digits of the PNG's sha256>.png
    assert all(re.fullmatch(r"figures/[a-z0-9_]+-[0-9a-f]{12}\.png", f) for f in figures)
    names = {Path(f).stem.rsplit("-", 1)[0] for f in figures}
    for needed in ("six_story_time_histories", "six_story_higher_modes",
                   "six_story_bode", "six_story_pole_zero", "six_story_ground_motion",
                   "ucla_ground_motion", "ucla_roof_xi1", "ucla_bode"):
        assert needed in names, f"figure {needed} missing from the report"
    for rel in figures:
        data = (out / rel).read_bytes()
        assert data[:8] == PNG and len(data) > 1000, f"{rel} is not a PNG"
        assert hashlib.sha256(data).hexdigest()[:12] == Path(rel).stem[-12:]
    # every figure on disk is in the report, and the HTML embeds each one
    assert sorted(p.name for p in (out / "figures").iterdir()) == sorted(
        Path(f).name for f in figures)
    assert html.count("src='data:image/png;base64,iVBOR") == len(figures)
    # ... and embeds exactly the bytes of the files this run wrote, in order
    embedded = [base64.b64decode(m) for m in
                re.findall(r"src='data:image/png;base64,([A-Za-z0-9+/=]+)'", html)]
    assert embedded == [(out / rel).read_bytes() for rel in figures]
    manifest = json.loads((out / ".modalctl-manifest.json").read_text())
    assert sorted(manifest["files"]) == sorted(figures + ["report.md", "report.html"])
    assert "figures/" not in re.sub(r"<figcaption>.*?</figcaption>", "", html)


def test_report_example_2_gains_beside_the_paper(reproduced):
    md = reproduced[1]
    # paper 8.725e3, computed 8730.37 (Eq. 51's missing factor 2 restored)
    assert row(md, "s_1 (N/m)")[:4] == ["s_1 (N/m)", "8725", "8730", "+0.06 %"]
    assert row(md, "d_1 (N s/m)")[1:3] == ["5.396e5", "5.430e5"]
    assert row(md, "G1[5] (N/m)")[1:3] == ["4805", "4807"]     # zero-based floor
    assert row(md, "G2[1] (N s/m)")[1:3] == ["13912", "1.3997e5"]


def test_report_appendix_a_and_example_1(reproduced):
    md = reproduced[1]
    assert row(md, "omega_1^2 (rad^2/s^2)")[1:3] == ["57.2", "57.26"]
    assert row(md, "k_6* (1e9 N/m)")[1:3] == ["1.2836", "1.2840"]
    assert row(md, "2 xi_6 omega_6 (1/s)")[1:3] == ["4.2261", "4.2667"]
    assert row(md, "g1 (1/s^2)")[1:3] == ["0.2517", "0.2492"]
    assert row(md, "beta")[1:3] == ["5.6881", "5.6777"]
    # the spillover rows: increases are compared in percentage points
    inc = row(md, "increase of var q_2 (%)")
    assert inc[1] == "17.84" and inc[3].endswith("points")


def test_report_ucla_tables(reproduced):
    md = reproduced[1]
    s1 = row(md, "s_1 (kN/m)")
    assert s1[1] == "4718" and s1[2] == "4676", s1     # paper 4.718e3 kN/m
    assert row(md, "T_2 (s)")[1:3] == ["0.2198", "0.2198"]
    t2 = row(md, "xi1 = 1 %: uncontrolled (cm)")
    assert t2[1] == "23.39"
    assert float(t2[2]) > 5
    assert "SUBSTITUTE" in md


def test_report_table_1_and_frequency_domain(reproduced):
    md = reproduced[1]
    t1 = row(md, "max disp (cm)")
    assert t1[1] == "8.88" and t1[4] == "3.36" and "±" in t1[5]
    assert row(md, "reduction max disp (%)")[6].endswith("points")
    # H2 table: RMS of the roof displacement in cm for the three systems
    rms = row(md, "z[5] RMS (cm)")
    assert [float(x) for x in rms[1:]] == pytest.approx([9.561, 3.717, 2.868], abs=2e-3)
    # the Lyapunov cross-check rows agree to round-off
    for line in md.splitlines():
        if "roof displacement z[5] variance" in line:
            assert float(line.strip("|").split("|")[-1]) < 1e-8
    assert "six-story building: closed-loop modes with MIMSC (Ex. 2)" in md
    assert "Control effort on the same footing" in md


def test_report_summary_errata_versions(reproduced):
    out, md, html, progress = reproduced[:4]
    assert md.index("## Summary") < md.index("## Appendix A")
    assert row(md, "python-control")[1] == control.__version__
    for pkg in ("modalctl", "numpy", "scipy", "slycot"):
        row(md, pkg)
    errata = ROOT / "docs" / "errata.md"
    if errata.is_file():
        first = errata.read_text().splitlines()[0].lstrip("# ")
        assert f"## {first}" in md and first in html
    lines = [s for s in progress.splitlines() if s.startswith("modalctl reproduce [")]
    assert len(lines) >= 10, progress
    assert "<table>" in html and '<h2 id="summary">Summary</h2>' in html
    # a table of contents links every section; the page scales on phones
    assert "<li class='toc2'><a href='#summary'>Summary</a></li>" in html
    assert '<meta name="viewport" content="width=device-width, initial-scale=1">' in html
    for ident in re.findall(r"<a href='#([^']+)'>", html):
        assert html.count(f' id="{ident}"') == 1, ident
    assert md.startswith("<!-- generated by modalctl ")


def test_reproduce_rejects_bad_arguments(tmp_path):
    with pytest.raises(ValueError, match="seeds must be at least 1"):
        modalctl.reproduce(tmp_path, seeds=0, progress=False)
    with pytest.raises(TypeError, match="seeds must be an int"):
        modalctl.reproduce(tmp_path, seeds=2.5, progress=False)
    with pytest.raises(FileNotFoundError):
        modalctl.reproduce(tmp_path, record=tmp_path / "none.AT2", progress=False)


# ---------------------------------------------------------------------------
# Writing the report folder safely (the rules themselves: test_output.py)
# ---------------------------------------------------------------------------

SIX_STORY = ROOT / "docs" / "six_story.toml"
HOSTILE = ('Examples 1 and 2 <script>alert(1)</script> [js](javascript:alert(1)) '
           '[quote](https://example.org/a"onmouseover="alert(1)) [ok](https://example.org) '
           '[rel](docs/x.md) <img src=x onerror=alert(1)> [data](data:text/html,x)')


def snapshot(folder: Path) -> dict:
    return {p.relative_to(folder).as_posix(): p.read_bytes()
            for p in sorted(folder.rglob("*")) if p.is_file()}


def design_text(ratios: str = "0.01, 0.015, 0.02, 0.025, 0.03, 0.035") -> str:
    text = SIX_STORY.read_text()
    text = re.sub(r'(?m)^description = .*$', lambda m: f"description = '{HOSTILE}'", text)
    return re.sub(r"(?m)^ratios = \[[^\]]*\]", f"ratios = [{ratios}]", text)


@pytest.fixture(scope="module")
def designed(tmp_path_factory):
    """A design report of the six-story file (hostile description) in a folder
    that also holds a plot of the user's in figures/."""
    base = tmp_path_factory.mktemp("design")
    model = base / "six.toml"
    model.write_text(design_text())
    out = base / "out"
    (out / "figures").mkdir(parents=True)
    (out / "figures" / "my_plot.png").write_bytes(PNG + b"the user's")
    rep = report.design_report(model, out, progress=False)
    return model, out, rep


def test_design_report_files_manifest_and_users_files(designed):
    model, out, rep = designed
    snap = snapshot(out)
    assert snap["figures/my_plot.png"] == PNG + b"the user's"
    manifest = json.loads(snap[".modalctl-manifest.json"])
    assert set(manifest["files"]) == {"report.md", "report.html"} | {
        p.relative_to(out).as_posix() for p in rep.figures}
    for rel, digest in manifest["files"].items():
        assert hashlib.sha256(snap[rel]).hexdigest() == digest
    assert set(snap) == set(manifest["files"]) | {".modalctl-manifest.json",
                                                 "figures/my_plot.png"}


def test_report_html_escapes_a_design_description(designed):
    html = designed[2].html.read_text(encoding="utf-8")
    body = html[html.index("<body>"):]
    assert "<script" not in body and "<img src=x" not in body
    assert "&lt;script&gt;alert(1)&lt;/script&gt;" in body
    assert "javascript:" not in re.sub(r">[^<]*<", "><", body)   # never in a tag
    assert 'href="javascript' not in body and "href='javascript" not in body
    assert 'onmouseover="' not in body and "data:text/html" not in re.sub(
        r">[^<]*<", "><", body)
    assert '<a href="https://example.org">ok</a>' in body
    assert '<a href="docs/x.md">rel</a>' in body
    assert "[js](javascript:alert(1))" in body                   # shown as text


def test_a_rerun_that_fails_leaves_the_previous_report_intact(designed, tmp_path,
                                                              monkeypatch, capsys):
    """ENOSPC while staging, then Ctrl-C between moving report.md and
    report.html (new figures already in place): the CLI exits 1 and 130, and
    the folder is byte for byte the previous report."""
    # internal: staging is patched to fail mid-commit
    from modalctl.io import output as _output
    model, out, _ = designed
    work = tmp_path / "out"
    shutil.copytree(out, work)
    before = snapshot(work)
    changed = tmp_path / "changed.toml"        # other damping: other figures
    changed.write_text(design_text("0.02, 0.02, 0.02, 0.02, 0.02, 0.02"))

    def no_space(path, data, real=_output._write_file):
        if Path(path).name == "report.md":
            raise OSError(28, "No space left on device")
        real(path, data)
    monkeypatch.setattr(_output, "_write_file", no_space)
    assert cli.main(["design", str(changed), "--out", str(work), "--quiet"]) == 1
    assert "No space left on device" in capsys.readouterr().err
    assert snapshot(work) == before
    monkeypatch.undo()

    moved = []

    def interrupt(src, dst, real=_output._replace):
        if Path(dst).name == "report.html":
            raise KeyboardInterrupt
        moved.append(Path(dst).name)
        real(src, dst)
    monkeypatch.setattr(_output, "_replace", interrupt)
    assert cli.main(["design", str(changed), "--out", str(work), "--quiet"]) == 130
    err = capsys.readouterr().err
    assert err == "modalctl design: interrupted\n"
    assert "report.md" in moved and any(n.startswith("design_bode-") for n in moved)
    assert snapshot(work) == before
    assert not list(work.glob(".modalctl-*tmp*")) and not (work / ".modalctl.lock").exists()


def test_a_foreign_report_is_refused_before_the_work(tmp_path):
    (tmp_path / "report.md").write_text("# my notes\n")
    with pytest.raises(report.OutputConflictError, match=r"report\.md exists and was "
                                                         r"not written by modalctl"):
        modalctl.reproduce(tmp_path, seeds=1, progress=False)
    assert snapshot(tmp_path) == {"report.md": b"# my notes\n"}


def test_a_locked_folder_is_refused_naming_the_holder(tmp_path):
    # internal: OutputDir's lock is held to meet a locked folder
    from modalctl.io.output import OutputDir
    with OutputDir(tmp_path):
        with pytest.raises(report.OutputLockedError, match=f"pid {os.getpid()}"):
            modalctl.reproduce(tmp_path, seeds=1, progress=False)


def test_a_report_written_before_manifests_is_adopted(designed, tmp_path):
    """The files of an old report (no manifest, fixed figure names) are
    replaced and removed; a user's file with the same bytes stays."""
    model, out, rep = designed
    old = tmp_path / "old"
    (old / "figures").mkdir(parents=True)
    png = rep.figures[0].read_bytes()
    (old / "figures" / "design_bode.png").write_bytes(png)
    (old / "figures" / "copy_of_bode.png").write_bytes(png)      # not linked
    (old / "report.md").write_text(
        "# modalctl design report: six\n\n![Bode](figures/design_bode.png)\n\n"
        "**Software**\n\n| package | version |\n| --- | --- |\n| modalctl | 0.1.0 |\n")
    (old / "report.html").write_text(
        "<!DOCTYPE html>\n<html><head><meta charset='utf-8'><title>modalctl design "
        "report: six</title></head><body><img src='data:image/png;base64,"
        + base64.b64encode(png).decode() + "'/><table><caption>Software</caption>"
        "</table></body></html>\n")
    adopted = report._adopt_report(old)
    assert set(adopted) == {"report.md", "report.html", "figures/design_bode.png"}
    report.design_report(model, old, progress=False)
    names = sorted(p.name for p in (old / "figures").iterdir())
    assert "design_bode.png" not in names and "copy_of_bode.png" in names
    assert (old / "report.md").read_text().startswith("<!-- generated by modalctl")


def test_a_report_without_the_marker_is_not_adopted(tmp_path):
    (tmp_path / "report.md").write_text("# modalctl design report: mine\n")
    (tmp_path / "report.html").write_text("<!DOCTYPE html>\n<p>mine</p>")
    assert report._adopt_report(tmp_path) == {}


# --- report content: labels, units, explanations (w2) ---------------------------

def test_report_labels_reductions_as_percentages(reproduced):
    md = reproduced[1]
    for q in ("max disp", "max vel", "max acc", "rms disp", "rms vel", "rms acc"):
        assert row(md, f"reduction {q} (%)")
    assert "reduction max disp (cm)" not in md and "reduction max acc (cm/s^2)" not in md


def test_report_h2_units(reproduced):
    md = reproduced[1]
    assert row(md, "z[5]: H2 norm (s^1.5)") and row(md, "drift[0]: H2 norm (s^1.5)")
    assert row(md, "a[5]: H2 norm (s^-0.5)")
    assert row(md, "u[5]: H2 norm (N s^1.5/m)") and row(md, "u (vector): H2 norm (N s^1.5/m)")
    assert row(md, "z[4]: H2 norm (s^1.5)")                  # UCLA
    for wrong in ("m s^1.5", "m/s^2 s^1.5", "(N s^1.5)"):
        assert wrong not in md
    assert "feed-through from a_g" in md and "H2 norm is infinite" in md


def test_report_shows_the_overdamped_ucla_mode_as_real_poles(reproduced):
    md = reproduced[1]
    section = md[md.index("UCLA building: closed-loop modes with MIMSC"):]
    first = next(line for line in section.splitlines() if line.startswith("| 0 |"))
    cells = [c.strip() for c in first.strip("|").split("|")]
    assert cells[1] == "yes" and cells[2] == "-1.336, -96.66"
    assert cells[3] == "overdamped" and cells[4] == cells[5] == "–"
    assert "431" not in first and "1.809" not in first and "11.37" not in first
    assert "overdamps mode 0" in md and "-1.336, -96.66 rad/s" in md
    # zero-based mode indices in every closed-loop mode table
    six = md[md.index("six-story building: closed-loop modes with MIMSC"):]
    assert [line.split("|")[1].strip() for line in six.splitlines()
            if re.match(r"\| \d \|", line)][:6] == ["0", "1", "2", "3", "4", "5"]


def test_report_explains_example_1_beta_by_computed_hypotheses(reproduced):
    md = reproduced[1]
    betas = {r[0]: r[2] for r in (row(md, h) for h in (
        "unrounded, computed omega_1^2 = 57.26", "gamma rounded to 0.0044 first",
        "unrounded, the paper's omega_1^2 = 57.2 and 2 xi_1 omega_1 = 0.1513"))}
    assert list(betas.values()) == ["5.6777", "5.6956", "5.6811"]
    assert "rounds gamma to 0.0044 before computing beta" not in md
    assert "5.6881 itself is not explained" in md
    assert "g2 = 0.8606 is its printed beta times" in md


def test_report_states_the_seeds_of_every_table_1_statistic(reproduced):
    md = reproduced[1]
    assert report.DEFAULT_SEEDS == 100            # seeds 0-99 unless asked
    assert "mean ± sd over seeds 0-1 (2 realisations" in md       # --seeds 2
    assert "on average over seeds 0-1" in md
    assert "(mean peaks over seeds 0-1)" in md


def test_report_figures_numbered_in_order_with_distinct_captions(reproduced):
    md = reproduced[1]
    captions = re.findall(r"^\*(Figure (\d+): [^*]+)\*$", md, flags=re.M)
    assert [int(k) for _, k in captions] == list(range(1, len(captions) + 1))
    assert len({c for c, _ in captions}) == len(captions)
    bode = [c for c, _ in captions if "Bode" in c]
    assert len(bode) == 2 and "six-story" in bode[0] and "UCLA" in bode[1]
    assert "(s^2)" in bode[0] and "rad/s" in bode[0]
    pz = [c for c, _ in captions if "poles (x)" in c]
    assert len(pz) == 2 and "six-story" in pz[0] and "UCLA" in pz[1]


def test_report_states_the_ucla_force_levels(reproduced):
    md = reproduced[1]
    section = md[md.index("peak control forces under"):]
    peaks = [float(row(section, f"u[{j}]")[1]) for j in range(5)]
    total = float(row(section, "total (sum over floors, peak in time)")[1])
    weight = float(row(section, "building weight (sum of floor masses x g)")[1])
    assert min(peaks) > 50 and total >= max(peaks) and 0.1 < total / weight < 1
    text = (f"The design needs {document._fmt(min(peaks), 3)}-{document._fmt(max(peaks), 3)}"
            f" kN per floor")
    assert text in md
    assert f"{100 * total / weight:.0f} % of the building's weight" in md


def test_report_sets_no_warning_filters():
    for path in (ROOT / "modalctl" / "paper").glob("*.py"):
        source = path.read_text(encoding="utf-8")
        assert "catch_warnings" not in source and "simplefilter" not in source, path.name


@pytest.mark.filterwarnings("ignore::modalctl.SpilloverWarning",
                            "ignore::modalctl.StabilityWarning",
                            "ignore::modalctl.SamplingWarning")
def test_report_beyond_the_paper_section_shows_the_studys_numbers(reproduced):
    from modalctl.paper.beyond import REPORT_SAMPLE_TIME, output_feedback_study, study_table
    md = reproduced[1]
    head = "## Beyond the paper: output feedback and implementation"
    assert md.count(head) == 1
    section = md[md.index(head):md.index("## Errata")]
    # the report's default excitation is the substitute, the study's default too
    table = study_table(output_feedback_study(sample_time=REPORT_SAMPLE_TIME))
    assert "| " + " | ".join(table.header) + " |" in section
    for cells in table.rows:
        assert "| " + " | ".join(cells) + " |" in section, cells
    assert "IMSC UNSTABLE, MIMSC stable" in section
    assert re.search(r"!\[Figure \d+: 10-story building, MIMSC[^\]]*\]"
                     r"\(figures/beyond_output_feedback-[0-9a-f]{12}\.png\)", section)
