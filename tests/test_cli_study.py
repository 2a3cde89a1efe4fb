"""``modalctl study STUDY.toml --out DIR``: files, exit codes, errors, folder rules, resume."""

import json
import re
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import modalctl as mc
from modalctl import cli

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "docs" / "six_story_study.toml"

TINY = """format_version = 2
name = "tiny"
[structure]
masses = 3.456e5
stiffnesses = 3.405e8
floors = 3
[damping]
ratios = 0.02
[designs.MIMSC]
method = "mimsc"
Q1 = 1e5
Q2 = 1e5
R1 = 0.1
[motions]
synthetic = "white_noise"
count = 2
seed = 0
duration = 1.0
dt = 0.01
params = {S0 = 0.0159, f_max = 10.0}
"""


def tiny(tmp_path, extra="", name="STUDY.toml"):
    path = tmp_path / name
    path.write_text(TINY + extra)
    return path


def run(*argv):
    return cli.main(["study", *map(str, argv)])


def test_the_example_study_writes_data_and_report(tmp_path, capsys):
    out = tmp_path / "out"
    assert run(EXAMPLE, "--out", out, "--quiet") == 0
    captured = capsys.readouterr()
    assert captured.err == "", "--quiet prints no progress"
    assert "24 runs" in captured.out and "MIMSC" in captured.out
    assert str(out / "report.html") in captured.out
    df = pd.read_parquet(out / "study.parquet")
    # IMSC, MIMSC and the uncontrolled runs of 4 motions x 2 structure samples
    assert len(df) == 24 and set(df["design"]) == {"uncontrolled", "IMSC", "MIMSC"}
    assert (df["error"] == "").all() and df["stable"].all()
    csv = pd.read_csv(out / "study.csv", keep_default_na=False)
    np.testing.assert_allclose(csv["peak_drift"], df["peak_drift"], rtol=1e-12)
    md = (out / "report.md").read_text()
    assert "Per design: reduction of peak_drift" in md and "10 % on the stiffnesses" in md
    names = sorted(p.name.rsplit("-", 1)[0] for p in (out / "figures").iterdir())
    assert names == ["force_cdf", "reduction_cdf"]
    manifest = json.loads((out / ".modalctl-manifest.json").read_text())["files"]
    assert {"study.parquet", "study.csv", "report.md", "report.html"} <= set(manifest)


def test_the_rows_equal_the_study_of_the_same_inputs(tmp_path):
    path = tiny(tmp_path)
    assert run(path, "--out", tmp_path / "out", "--quiet") == 0
    df = pd.read_parquet(tmp_path / "out" / "study.parquet")
    s = mc.io.study_file.load_study_file(path)
    ref = mc.study(s.structure, s.controllers(), s.suite())
    pd.testing.assert_frame_equal(df, ref, check_dtype=False)
    # the Parquet file keeps the configuration snapshot and the fingerprint
    assert df.attrs["fingerprint"] == ref.attrs["fingerprint"]
    assert df.attrs["config"] == ref.attrs["config"]


def test_progress_goes_to_stderr(tmp_path, capsys):
    assert run(tiny(tmp_path), "--out", tmp_path / "out") == 0
    captured = capsys.readouterr()
    assert "modalctl study [ 3/3] wrote" in captured.err
    assert "modalctl study [" not in captured.out


@pytest.mark.parametrize("change, message", [
    (("R1 = 0.1", "R1 = -1"), r"STUDY\.toml: \[designs\.MIMSC\] R1 must be > 0, got -1"),
    (("count = 2", "count = 2\nbogus = 1"), r"STUDY\.toml: \[motions\] unknown key 'bogus'"),
    (("params = {S0 = 0.0159, f_max = 10.0}", ""),
     r"STUDY\.toml: \[motions\] synthetic: synthetic_suite\('white_noise'\) needs S0"),
])
def test_invalid_study_files_exit_1_naming_file_table_key(tmp_path, capsys, change, message):
    path = tmp_path / "STUDY.toml"
    path.write_text(TINY.replace(*change))
    assert run(path, "--out", tmp_path / "out") == 1
    err = capsys.readouterr().err
    assert err.startswith("modalctl study: error: ")
    assert re.search(message, err), err
    assert not (tmp_path / "out" / "study.parquet").exists()


def test_unknown_metric_and_bad_options_name_their_table(tmp_path, capsys):
    assert run(tiny(tmp_path, '[metrics]\nkeep = ["peak_drift", "max_joy"]\n'),
               "--out", tmp_path / "out") == 1
    assert "[metrics] keep: unknown metric 'max_joy'" in capsys.readouterr().err


def test_missing_file_and_usage(tmp_path, capsys):
    assert run(tmp_path / "nothing.toml", "--out", tmp_path / "out") == 1
    assert "nothing.toml: study file not found" in capsys.readouterr().err
    with pytest.raises(SystemExit) as info:
        cli.main(["study", str(EXAMPLE)])          # --out is required
    assert info.value.code == 2


def test_a_foreign_file_stops_the_study_before_the_work(tmp_path, capsys, monkeypatch):
    out = tmp_path / "out"
    out.mkdir()
    (out / "study.csv").write_text("my own data")
    called = []
    monkeypatch.setattr(mc.analysis.study, "study", lambda *a, **k: called.append(1))
    assert run(tiny(tmp_path), "--out", out, "--quiet") == 2
    err = capsys.readouterr().err
    assert "study.csv exists and was not written by modalctl" in err
    assert (out / "study.csv").read_text() == "my own data" and not called


def test_force_overwrites_only_the_study_paths(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "study.csv").write_text("my own data")
    (out / "notes.txt").write_text("mine")
    assert run(tiny(tmp_path), "--out", out, "--quiet", "--force") == 0
    assert (out / "study.csv").read_text().startswith("design,")
    assert (out / "notes.txt").read_text() == "mine"


def test_a_locked_folder_exits_2(tmp_path, capsys):
    out = tmp_path / "out"
    out.mkdir()
    (out / ".modalctl.lock").write_text(json.dumps(
        {"pid": 1, "host": "elsewhere", "time": "now"}))
    assert run(tiny(tmp_path), "--out", out, "--quiet") == 2
    assert "is in use by another modalctl run" in capsys.readouterr().err


def test_ctrl_c_exits_130_and_leaves_the_folder_as_it_was(tmp_path, capsys, monkeypatch):
    out = tmp_path / "out"
    assert run(tiny(tmp_path), "--out", out, "--quiet") == 0
    before = {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()}

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt
    monkeypatch.setattr(mc.analysis.study, "study", interrupted)
    assert run(tiny(tmp_path, "[options]\nforce_limit = 1e5\n"), "--out", out,
               "--quiet") == 130
    assert capsys.readouterr().err.strip().endswith("modalctl study: interrupted")
    assert {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()} == before
    assert not (out / ".modalctl.lock").exists()


def test_an_interrupted_study_resumes_from_its_checkpoints(tmp_path, monkeypatch):
    path = tmp_path / "STUDY.toml"
    path.write_text("batch_size = 1\n" + TINY)          # one task per motion
    out = tmp_path / "out"
    assert run(path, "--out", out, "--quiet") == 0
    full = pd.read_parquet(out / "study.parquet")
    parts = sorted(next(out.glob(".modalctl-study-*")).glob("part-*.parquet"))
    assert len(parts) == 4                              # 2 designs x 2 motions
    parts[1].unlink()                                   # as if killed before it ended
    # internal: count the tasks that run (the engine's task function)
    import modalctl.analysis.study as engine
    ran = []
    real = engine._run_task
    monkeypatch.setattr(engine, "_run_task",
                        lambda task, *args: ran.append(task) or real(task, *args))
    assert run(path, "--out", out, "--quiet") == 0
    assert len(ran) == 1
    pd.testing.assert_frame_equal(pd.read_parquet(out / "study.parquet"), full)
    ran.clear()
    assert run(path, "--out", out, "--quiet", "--no-resume") == 0
    assert len(ran) == 4


def test_a_failed_run_is_counted_not_fatal(tmp_path, capsys):
    # a sample time far beyond pi / omega_max: every MIMSC loop fails to
    # build; the uncontrolled rows are kept
    path = tiny(tmp_path, "[options]\nsample_time = 5.0\n")
    assert run(path, "--out", tmp_path / "out", "--quiet") == 0
    df = pd.read_parquet(tmp_path / "out" / "study.parquet")
    failed = df[df["error"] != ""]
    assert set(failed["design"]) == {"MIMSC"} and (df[df["design"] == "uncontrolled"]
                                                   ["error"] == "").all()
    md = (tmp_path / "out" / "report.md").read_text()
    assert "## Failed runs" in md


def test_a_cov_sweep_and_a_tradeoff_add_their_figures(tmp_path):
    extra = ("[uncertainty]\nstiffness = [0.0, 0.3]\nsamples = 2\n"
             "[tradeoff]\nweights = {imsc = [1.0, 4.0], mimsc = [0.05, 0.2]}\n")
    path = tiny(tmp_path, extra.replace("[tradeoff]", '[designs.IMSC]\nmethod = "imsc"\n'
                                        'Q = [57.2, 1.0]\nR = 2.0\n[tradeoff]'))
    out = tmp_path / "out"
    assert run(path, "--out", out, "--quiet") == 0
    df = pd.read_parquet(out / "study.parquet")
    assert sorted(set(df["cov"])) == [0.0, 0.3] and len(df) == 2 * 3 * 2 * 2
    names = sorted(p.name.rsplit("-", 1)[0] for p in (out / "figures").iterdir())
    assert names == ["force_cdf", "instability_rate", "reduction_cdf", "tradeoff"]
    md = (out / "report.md").read_text()
    assert "Instability rate against the uncertainty level" in md
    assert "Weight sweep (modalctl.tradeoff)" in md


def test_a_scheduler_address_connects_a_client_and_closes_it(tmp_path, monkeypatch):
    distributed = pytest.importorskip("distributed")
    made = []

    class FakeClient:
        """Runs the tasks at once, in this process (no cluster in a unit test)."""

        def __init__(self, address):
            self.address, self.closed = address, False
            made.append(self)

        def map(self, fun, *iterables, pure=False):
            return [fun(*args) for args in zip(*iterables)]

        def gather(self, futures):
            return futures

        def close(self):
            self.closed = True
    monkeypatch.setattr(distributed, "Client", FakeClient)
    path = tmp_path / "STUDY.toml"
    path.write_text('scheduler = "tcp://127.0.0.1:8786"\n' + TINY)
    assert run(path, "--out", tmp_path / "out", "--quiet") == 0
    assert [c.address for c in made] == ["tcp://127.0.0.1:8786"] and made[0].closed
    df = pd.read_parquet(tmp_path / "out" / "study.parquet")
    assert len(df) == 4
