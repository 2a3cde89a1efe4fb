"""Tests of modalctl.records: reading PEER, SMC and text accelerograms."""

import os
import re
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from modalctl import (GroundMotion, ImplausibleRecordWarning, RecordFormatError,
                      near_fault_substitute, read_record, write_text_record)
# internal: the size cap MAX_RECORD_BYTES is patched to test the capped read
from modalctl.excitation import records as records_module
# internal: g is a module constant the facade does not export
from modalctl.excitation.ground_motion import G


def write(tmp_path, text, name="rec.AT2"):
    path = tmp_path / name
    if isinstance(text, bytes):
        path.write_bytes(text)
    else:
        path.write_text(text, encoding="utf-8")
    return path


PEER_HEAD = ("PEER NGA STRONG MOTION DATABASE RECORD\n"
             "TEST EVENT, TEST STATION, 000\n"
             "ACCELERATION TIME HISTORY IN UNITS OF G\n")


def peer(npts="10", dt="0.0100", values=None, header=None, units_line=None):
    """A small PEER file; values default to 10 numbers, 5 per line."""
    if values is None:
        values = [f"{0.01 * (i + 1):.6E}" for i in range(10)]
    rows = [" ".join(values[i:i + 5]) for i in range(0, len(values), 5)]
    head = PEER_HEAD
    if units_line is not None:
        head = head.replace("ACCELERATION TIME HISTORY IN UNITS OF G",
                            units_line)
    line4 = header if header is not None else f"{npts}    {dt}    NPTS, DT"
    return head + line4 + "\n" + "\n".join(rows) + "\n"


# ---------------------------------------------------------------------------
# the real files

class TestRealFiles:
    def test_nis090(self, records_dir):
        gm = read_record(records_dir / "NIS090.AT2")
        assert gm.n_samples == 4096
        assert gm.dt == 0.01
        assert gm.pga_g == pytest.approx(0.503, abs=0.002)
        assert gm.name == "NIS090"
        assert "KOBE" in gm.source

    def test_rrs228(self, records_dir):
        gm = read_record(records_dir / "RRS228.AT2")
        assert gm.n_samples == 1991
        assert gm.dt == 0.01
        assert gm.pga_g == pytest.approx(0.825, abs=0.002)
        t_peak = gm.time[np.argmax(np.abs(gm.acceleration))]
        assert t_peak == pytest.approx(2.74, abs=0.01)
        assert repr(gm) == ("GroundMotion(name='RRS228', dt=0.01 s, n=1991, "
                            "duration=19.90 s, PGA=8.09 m/s^2 (0.825 g))")

    def test_smc(self, records_dir):
        path = records_dir / "2516b_a.smc"
        gm = read_record(path)
        assert gm.n_samples == 41200
        assert gm.dt == 0.005
        # the text header states the peak: "pk acc =  3.91E+1" (cm/s^2)
        header_pga = float(re.search(r"pk acc\s*=\s*(\S+)",
                                     path.read_text()).group(1))
        assert header_pga == 39.1
        assert gm.pga * 100 == pytest.approx(header_pga, rel=0.002)
        assert "Reston" in gm.source

    @pytest.mark.parametrize("file, fmt", [("NIS090.AT2", "peer"),
                                           ("RRS228.AT2", "peer"),
                                           ("2516b_a.smc", "smc")])
    def test_detection_matches_explicit_format(self, records_dir, file, fmt):
        detected = read_record(records_dir / file)
        explicit = read_record(records_dir / file, format=fmt)
        assert detected == explicit
        with pytest.raises(RecordFormatError):
            read_record(records_dir / file,
                        format="smc" if fmt == "peer" else "peer")

    def test_consistent_dt_and_units_accepted(self, records_dir):
        gm = read_record(records_dir / "RRS228.AT2", dt=0.01, units="g",
                         name="Rinaldi")
        assert gm.name == "Rinaldi"
        with pytest.raises(ValueError, match="units='m/s2' disagrees"):
            read_record(records_dir / "RRS228.AT2", units="m/s2")
        with pytest.raises(ValueError, match="dt=0.02 s disagrees"):
            read_record(records_dir / "2516b_a.smc", dt=0.02)


# ---------------------------------------------------------------------------
# PEER

class TestPeer:
    def test_old_and_new_header(self, tmp_path):
        old = read_record(write(tmp_path, peer(), "old.AT2"))
        new = read_record(write(tmp_path, peer(
            header="NPTS=    10, DT=   .0100 SEC"), "new.AT2"))
        assert old.n_samples == new.n_samples == 10
        assert old.dt == new.dt == 0.01
        np.testing.assert_allclose(old.acceleration,
                                   0.01 * np.arange(1, 11) * G)
        np.testing.assert_array_equal(old.acceleration, new.acceleration)

    def test_units_cm_s2(self, tmp_path):
        gm = read_record(write(tmp_path, peer(
            units_line="ACCELERATION TIME HISTORY IN UNITS OF CM/S/S")))
        np.testing.assert_allclose(gm.acceleration,
                                   1e-4 * np.arange(1, 11))

    @pytest.mark.parametrize("text, match", [
        (peer(values=["1.0"] * 9), r"line 6: file ends after 9 values, but "
                                   r"NPTS=10 \(line 4\) announces 10"),
        (peer(values=["1.0"] * 11), r"line 7: more values than the 10"),
        (peer(values=["1.0"] * 4 + ["abc"] + ["1.0"] * 5),
         r"line 5: value 'abc' is not a number"),
        (peer(values=["1.0"] * 7 + ["nan"] + ["1.0"] * 2),
         r"line 6: non-finite value 'nan'"),
        (peer(values=["-inf"] + ["1.0"] * 9), r"line 5: non-finite value"),
        (peer(values=["1e999"] + ["1.0"] * 9), r"line 5: .* overflows"),
        (peer(values=["1.0"] * 9 + ["1_0"]), r"line 6: value '1_0' is not"),
        (peer(dt="0.0"), r"line 4: DT must be positive"),
        (peer(dt="-0.01"), r"line 4: DT must be positive"),
        (peer(dt="nan"), r"line 4: non-finite DT"),
        (peer(header="NPTS=    10, DT=   0 SEC"), r"line 4: DT must be"),
        (peer(npts="0"), r"line 4: NPTS must be positive, got 0"),
        (peer(npts="-3"), r"line 4: NPTS must be positive, got -3"),
        (peer(npts="10.5"), r"line 4: NPTS '10.5' is not an integer"),
        (peer(npts="9" * 30), r"line 4: NPTS .* implausibly large"),
        (peer(header="10 0.01"), r"line 4: malformed NPTS/DT header"),
        (peer(header="NPTS 10 DT 0.01"), r"line 4: malformed NPTS/DT"),
        (PEER_HEAD + "  0.1 0.2 0.3\n", r"line 4: malformed NPTS/DT"),
        (PEER_HEAD, r"line 3: file ends before line 4"),
        ("PEER NGA STRONG MOTION DATABASE RECORD\nEVENT\n"
         "10    0.0100    NPTS, DT\n" + "1.0 " * 10 + "\n",
         r"line 3: expected 'ACCELERATION"),
        (peer(units_line="VELOCITY TIME HISTORY IN UNITS OF CM/S"),
         r"line 3: expected 'ACCELERATION"),
        (peer(units_line="ACCELERATION TIME HISTORY IN UNITS OF FT/S/S"),
         r"line 3: unknown acceleration units 'FT/S/S'"),
        (peer(npts="1", values=["1.0"]), r"at least 2 samples"),
    ])
    def test_malformed(self, tmp_path, text, match):
        path = write(tmp_path, text)
        with pytest.raises(RecordFormatError, match=match) as info:
            read_record(path)
        assert str(path) in str(info.value)

    @pytest.mark.parametrize("data, match", [
        (b"", "file is empty"),
        (b"   \n\n \r\n", "file is empty"),
        (b"\xff\xfe\x00P\x00E\x00E\x00R", "not a text file"),
        (peer().replace("1.000000E-02", "1.00000\xe9E-02").encode("latin-1"),
         r"line 5: not text \(byte 8 of the line is not valid UTF-8"),
        (b"PEER\x00NGA\n", "NUL byte at offset 4"),
    ])
    def test_not_a_record(self, tmp_path, data, match):
        path = write(tmp_path, data)
        with pytest.raises(RecordFormatError, match=match) as info:
            read_record(path)
        assert str(path) in str(info.value)

    def test_crlf_and_bom(self, tmp_path):
        text = "\ufeff" + peer().replace("\n", "\r\n")
        gm = read_record(write(tmp_path, text))
        assert gm.n_samples == 10


# ---------------------------------------------------------------------------
# SMC

def small_smc(records_dir, n_header=16, n_values=16, data_type="2"):
    """The real SMC header announcing `n_header` samples, and `n_values`."""
    lines = (records_dir / "2516b_a.smc").read_text().splitlines()
    head, data = lines[:35], lines[35:]
    head[0] = head[0].replace("2", data_type, 1)
    head[13] = f"{n_header:10d}" + head[13][10:]  # integer header entry 17
    values = "".join(data)[:10 * n_values]
    rows = [values[i:i + 80] for i in range(0, len(values), 80)]
    return "\n".join(head + rows) + "\n"


class TestSmc:
    def test_small_file(self, tmp_path, records_dir):
        gm = read_record(write(tmp_path, small_smc(records_dir), "s.smc"))
        assert gm.n_samples == 16 and gm.dt == 0.005
        assert gm.acceleration[0] == pytest.approx(2.3489e-2 / 100)
        assert gm.acceleration[1] == pytest.approx(-1.6646e-2 / 100)

    @pytest.mark.parametrize("kwargs, match", [
        (dict(n_values=15), r"line 37: file ends after 15 values, but "
                            r"integer header entry 17 \(line 14\) announces"),
        (dict(n_values=17), r"line 38: more values than the 16"),
        (dict(n_header=0), r"line 14: number of samples .* got 0"),
        (dict(n_header=-32768), r"line 14: number of samples"),
        (dict(data_type="3"), r"line 1: SMC data type 3 .* not a corrected"),
    ])
    def test_malformed(self, tmp_path, records_dir, kwargs, match):
        path = write(tmp_path, small_smc(records_dir, **kwargs), "s.smc")
        with pytest.raises(RecordFormatError, match=match) as info:
            read_record(path)
        assert str(path) in str(info.value)

    @pytest.mark.parametrize("line, edit, match", [
        (12, lambda s: s[:10] + "       abc" + s[20:],
         r"line 12: integer header entry 'abc'"),
        (13, lambda s: s[:70] + "          ",
         r"line 13: expected 8 integer header fields of width 10, found 7"),
        (13, lambda s: s[:30] + "          " + s[40:],
         r"line 13: integer header field 4 \(columns 31-40\) is blank"),
        (18, lambda s: s[:15] + "  1.7000000E+38" + s[30:],
         r"line 18: sampling rate \(real header entry 2\)"),
        (18, lambda s: s[:15] + " -2.0000000E+02" + s[30:],
         r"line 18: sampling rate"),
        (19, lambda s: s[:15] + "            nan" + s[30:],
         r"line 19: non-finite real header entry"),
        (13, lambda s: s[:70] + "        99", r"file ends inside the 99 "
                                             r"comment lines"),
        (36, lambda s: s[:10] + "    x.yE-2" + s[20:],
         r"line 36: value 'x.yE-2' is not a number"),
    ])
    def test_malformed_header(self, tmp_path, records_dir, line, edit, match):
        lines = small_smc(records_dir).splitlines()
        lines[line - 1] = edit(lines[line - 1].ljust(80))
        path = write(tmp_path, "\n".join(lines) + "\n", "s.smc")
        with pytest.raises(RecordFormatError, match=match):
            read_record(path)

    def test_truncated_header(self, tmp_path, records_dir):
        text = "\n".join(small_smc(records_dir).splitlines()[:20])
        with pytest.raises(RecordFormatError, match="ends inside the SMC "
                                                    "header"):
            read_record(write(tmp_path, text, "s.smc"))


# ---------------------------------------------------------------------------
# plain text

class TestText:
    def test_round_trip(self, tmp_path):
        gm = near_fault_substitute()
        path = write_text_record(gm, tmp_path / "nf.txt")
        back = read_record(path, units="m/s2")
        np.testing.assert_array_equal(back.acceleration, gm.acceleration)
        assert back.dt == pytest.approx(gm.dt, rel=1e-12)
        assert back.name == "nf"
        assert path.read_text().startswith("# name: substitute for Rinaldi")

    def test_one_column_and_units(self, tmp_path):
        path = write(tmp_path, "# comment\n0.1\n\n-0.2\n0.3\n", "a.txt")
        gm = read_record(path, dt=0.02, units="g")
        np.testing.assert_allclose(gm.acceleration,
                                   np.array([0.1, -0.2, 0.3]) * G)
        assert gm.dt == 0.02
        gm = read_record(path, format="text", dt=0.02, units="cm/s2")
        np.testing.assert_allclose(gm.acceleration, [1e-3, -2e-3, 3e-3])
        gm = read_record(path, dt=0.02, units="mm/s2")
        np.testing.assert_allclose(gm.acceleration, [1e-4, -2e-4, 3e-4])

    def test_two_columns_csv(self, tmp_path):
        path = write(tmp_path, "1.00, 0.5\n1.01, 0.6\n1.02, 0.7\n", "a.csv")
        gm = read_record(path, units="m/s2")
        assert gm.dt == pytest.approx(0.01)
        np.testing.assert_array_equal(gm.acceleration, [0.5, 0.6, 0.7])
        assert "time origin moved from t=1 s" in gm.source

    @pytest.mark.parametrize("text, kwargs, match", [
        ("0.1\n0.2\n", {}, r"one-column text record; give .* dt="),
        ("0 0.1\n0.01 0.2\n0.03 0.3\n", {},
         r"line 2: time step 0.01 s differs from the mean step 0.015 s"),
        ("0 0.1\n0 0.2\n", {}, "does not increase"),
        ("0 0.1\n0.01 0.2\n0.02\n", {}, r"line 3: 1 columns, but line 1"),
        ("0 1 2\n", {}, r"line 1: 3 columns"),
        ("# only a comment\n", {}, "no data"),
        ("0 0.1\n", {}, "at least 2 samples"),
        ("0 0.1\n0.01 abc\n", {}, r"line 2: value 'abc' is not a number"),
        ("0 0.1\n0.01 inf\n", {}, r"line 2: non-finite value 'inf'"),
        ("0 1e308\n0.01 1e308\n", dict(units="g"), "overflows when converted"),
    ])
    def test_malformed(self, tmp_path, text, kwargs, match):
        path = write(tmp_path, text, "a.txt")
        with pytest.raises(RecordFormatError, match=match) as info:
            read_record(path, **{"units": "m/s2", **kwargs})
        assert str(path) in str(info.value)

    def test_units_needed(self, tmp_path):
        path = write(tmp_path, "0 0.1\n0.01 0.2\n", "a.txt")
        with pytest.raises(RecordFormatError, match="not a PEER or SMC"):
            read_record(path)
        with pytest.raises(ValueError, match="units is required"):
            read_record(path, format="text")
        with pytest.raises(ValueError, match="dt=0.02 s disagrees"):
            read_record(path, units="g", dt=0.02)


# ---------------------------------------------------------------------------
# arguments

def test_argument_errors(tmp_path):
    path = write(tmp_path, peer())
    with pytest.raises(FileNotFoundError):
        read_record(tmp_path / "missing.AT2")
    with pytest.raises(TypeError, match="path must be"):
        read_record(3)
    with pytest.raises(ValueError, match="format must be"):
        read_record(path, format="at2")
    with pytest.raises(ValueError, match="units must be one of"):
        read_record(path, units="ft/s2")
    with pytest.raises(ValueError, match="dt must be a finite positive"):
        read_record(path, dt=0.0)
    with pytest.raises(TypeError, match="dt must be a real number"):
        read_record(path, dt="0.01")
    with pytest.raises(TypeError, match="name must be a str"):
        read_record(path, name=5)
    with pytest.raises(TypeError, match="motion must be a GroundMotion"):
        write_text_record(np.zeros(3), tmp_path / "x.txt")


# ---------------------------------------------------------------------------
# fuzzing: any input gives a GroundMotion or a RecordFormatError

def _read_or_format_error(path, data, **kwargs):
    path.write_bytes(data)
    try:
        result = read_record(path, **kwargs)
    except RecordFormatError:
        return
    assert isinstance(result, GroundMotion)


def _mutate(base, edits):
    data = bytearray(base)
    for pos, replacement in edits:
        pos %= max(len(data), 1)
        data[pos:pos + 1] = replacement
    return bytes(data)


_EDITS = st.lists(st.tuples(st.integers(0, 10_000), st.binary(max_size=3)),
                  min_size=1, max_size=8)
_FUZZ = settings(max_examples=200, deadline=None,
                 suppress_health_check=[HealthCheck.too_slow])


@pytest.fixture(scope="module")
def fuzz_path(tmp_path_factory):
    return tmp_path_factory.mktemp("fuzz") / "record.dat"


@_FUZZ
@given(data=st.binary(max_size=400))
def test_fuzz_any_bytes(fuzz_path, data):
    _read_or_format_error(fuzz_path, data)
    _read_or_format_error(fuzz_path, data, format="text", units="g")


@_FUZZ
@given(edits=_EDITS)
def test_fuzz_mutated_peer(fuzz_path, edits):
    base = peer(header="NPTS=    10, DT=   .0100 SEC").encode()
    _read_or_format_error(fuzz_path, _mutate(base, edits))
    _read_or_format_error(fuzz_path, _mutate(peer().encode(), edits))


@pytest.fixture(scope="module")
def smc_base(records_dir):
    return small_smc(records_dir).encode()


@_FUZZ
@given(edits=_EDITS)
def test_fuzz_mutated_smc(fuzz_path, smc_base, edits):
    _read_or_format_error(fuzz_path, _mutate(smc_base, edits))


# ---------------------------------------------------------------------------
# files cut inside their last number

def _cut(records_dir, tmp_path, name, k):
    data = (records_dir / name).read_bytes()
    path = tmp_path / f"cut{k}_{name}"
    path.write_bytes(data[:-k])
    return path


@pytest.mark.parametrize("name, k_max", [("RRS228.AT2", 30), ("NIS090.AT2", 16),
                                         ("2516b_a.smc", 24)])
def test_real_record_cut_off(records_dir, tmp_path, name, k_max):
    # cutting only the final newline leaves the record intact; cutting any
    # further, inside the last number or before it, is refused (without the
    # check, RRS228 cut by 2 bytes read its last sample x100, SMC by 4 x1000)
    whole = read_record(records_dir / name)
    once = read_record(_cut(records_dir, tmp_path, name, 1))
    assert once.dt == whole.dt
    np.testing.assert_array_equal(once.acceleration, whole.acceleration)
    for k in range(2, k_max + 1):
        path = _cut(records_dir, tmp_path, name, k)
        with pytest.raises(RecordFormatError, match=re.escape(str(path))
                           + r", line \d+: ") as info:
            read_record(path)
        assert re.search("cut off|file ends after|is not a number", str(info.value))


@pytest.mark.parametrize("values, match", [
    # the last value cut: digits after the point, exponent, exponent sign
    (["1.000000E-02"] * 9 + ["1.00000E-02"],
     r"line 6: value '1.00000E-02' does not have the shape of the data \(6 "
     r"digits after the point, a 2-digit exponent after E and a sign, like "
     r"'1.000000E-02' on line 5\); the file is cut off"),
    (["1.000000E-02"] * 9 + ["1.000000E-0"], r"line 6: value '1.000000E-0'"),
    (["1.000000E-02"] * 9 + ["1.000000"], r"line 6: .* does not have the shape"),
    (["1.000000E-02"] * 9 + ["1."], r"line 6: .* does not have the shape"),
    (["0.5"] * 9 + ["0."], r"line 6: value '0\.' .* \(1 digit after the point, "
                           r"no exponent"),
    # a corrupted value in the middle is refused as well
    (["1.000000E-02"] * 3 + ["1.0E-02"] + ["1.000000E-02"] * 6, r"line 5: "),
])
def test_peer_value_shapes(tmp_path, values, match):
    with pytest.raises(RecordFormatError, match=match):
        read_record(write(tmp_path, peer(values=values)))


def test_peer_short_line_inside_the_data(tmp_path):
    text = peer(values=["1.000000E-02"] * 10).replace(
        "1.000000E-02\n1.000000E-02 ", "1.000000E-02\n1.000000E-02\n", 1)
    with pytest.raises(RecordFormatError, match=r"line 6: 1 values, but line 5 "
                                                r"holds 5; only the last data"):
        read_record(write(tmp_path, text))
    longer = PEER_HEAD + "10 0.0100 NPTS, DT\n" + "\n".join(
        [" ".join(["1.000000E-02"] * 4), " ".join(["1.000000E-02"] * 6)]) + "\n"
    with pytest.raises(RecordFormatError, match=r"line 6: 6 values, but line 5 "
                                                r"holds 4"):
        read_record(write(tmp_path, longer))


def test_peer_last_line_may_be_short(tmp_path):
    gm = read_record(write(tmp_path, peer(npts="7", values=[
        f"{v:.6E}" for v in (-0.1, 0.2, -0.3, 0.4, 0.5, 0.06, -7.0)])))
    np.testing.assert_allclose(gm.acceleration / G,
                               [-0.1, 0.2, -0.3, 0.4, 0.5, 0.06, -7.0])


def test_smc_field_cut_off(tmp_path, records_dir):
    text = small_smc(records_dir)           # 16 values: 2 full lines of 8
    path = write(tmp_path, text[:-5], "s.smc")  # last field "-5.6420E-3"[:6]
    with pytest.raises(RecordFormatError, match=r"line 37: data field 8 \(columns"
                                                r" 71-80\) is only 6 characters"
                                                r" wide; the line is cut off"):
        read_record(path)
    lines = text.splitlines()
    lines[35] = lines[35][:10] + "   2.34E-2" + lines[35][20:]
    with pytest.raises(RecordFormatError, match=r"line 36: value '2\.34E-2' does "
                                                r"not have the shape of the data "
                                                r"\(4 digits after the point"):
        read_record(write(tmp_path, "\n".join(lines) + "\n", "s.smc"))


def test_text_records_are_not_shape_checked(tmp_path):
    # documented: free-format text cannot be checked (no common shape)
    gm = read_record(write(tmp_path, "0 0.5\n0.01 0.25\n0.02 1e-3\n", "a.txt"),
                     units="m/s2")
    np.testing.assert_array_equal(gm.acceleration, [0.5, 0.25, 1e-3])


# ---------------------------------------------------------------------------
# only regular files, at most MAX_RECORD_BYTES

def test_directory_refused(tmp_path):
    with pytest.raises(RecordFormatError, match=re.escape(str(tmp_path))
                       + r": not a regular file \(a directory\)"):
        read_record(tmp_path)


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="no FIFOs")
def test_fifo_refused_without_blocking(tmp_path):
    fifo = tmp_path / "pipe.AT2"
    os.mkfifo(fifo)
    # no writer: opening it blocking would hang forever
    with pytest.raises(RecordFormatError, match=r"pipe\.AT2: not a regular file "
                                                r"\(a FIFO\)"):
        read_record(fifo)


@pytest.mark.skipif(not Path("/dev/zero").exists(), reason="no /dev/zero")
def test_device_refused():
    with pytest.raises(RecordFormatError, match=r"/dev/zero: not a regular file "
                                                r"\(a device\)"):
        read_record("/dev/zero", units="g", dt=0.01)


def test_symlink_to_regular_file_read(tmp_path):
    target = write(tmp_path, peer())
    link = tmp_path / "link.AT2"
    try:
        link.symlink_to(target)
    except OSError:
        pytest.skip("cannot create symbolic links here")
    assert read_record(link).n_samples == 10


def test_size_cap(tmp_path, monkeypatch):
    path = write(tmp_path, peer())
    assert records_module.MAX_RECORD_BYTES == 256 * 2 ** 20
    monkeypatch.setattr(records_module, "MAX_RECORD_BYTES", path.stat().st_size)
    assert read_record(path).n_samples == 10
    monkeypatch.setattr(records_module, "MAX_RECORD_BYTES", path.stat().st_size - 1)
    with pytest.raises(RecordFormatError, match=r"rec\.AT2: larger than \d+ bytes "
                                                r"\(MAX_RECORD_BYTES\)"):
        read_record(path)


# ---------------------------------------------------------------------------
# title lines read leniently, numbers strictly

def test_latin1_title_and_comment_lines(tmp_path):
    text = peer().replace("TEST STATION", "D\xfczce STATION").encode("latin-1")
    gm = read_record(write(tmp_path, text))
    assert gm.n_samples == 10
    assert "D\ufffdzce STATION" in gm.source
    gm = read_record(write(tmp_path, "# Stati\xf3n\n0 0.1\n0.01 0.2\n".encode(
        "latin-1"), "a.txt"), units="g")
    assert gm.n_samples == 2
    with pytest.raises(RecordFormatError, match=r"a\.txt, line 2: not text"):
        read_record(write(tmp_path, b"0 0.1\n0.01 0.2\xb5\n", "a.txt"), units="g")
    with pytest.raises(RecordFormatError, match=r"rec\.AT2, line 4: not text"):
        read_record(write(tmp_path, peer(header="10 0.0100 NPTS, DT\xb0").encode(
            "latin-1")))


def test_latin1_smc_text_header(tmp_path, records_dir):
    lines = small_smc(records_dir).splitlines()
    lines[5] = lines[5].replace("Reston", "R\xe9ston")
    gm = read_record(write(tmp_path, ("\n".join(lines) + "\n").encode("latin-1"),
                           "s.smc"))
    assert gm.n_samples == 16 and "R\ufffdston" in gm.source
    lines[12] = lines[12][:5] + "\xb1" + lines[12][6:]
    with pytest.raises(RecordFormatError, match=r"line 13: not text"):
        read_record(write(tmp_path, ("\n".join(lines) + "\n").encode("latin-1"),
                          "s.smc"))


# ---------------------------------------------------------------------------
# implausible peaks

def test_pga_above_10_g_warns(tmp_path):
    # a record in cm/s^2 read as m/s^2: PGA 500 m/s^2 = 51 g
    path = write(tmp_path, "0 0.0\n0.01 500.0\n0.02 -120.0\n", "a.txt")
    with pytest.warns(ImplausibleRecordWarning,
                      match=r"a\.txt: PGA = 51 g \(500 m/s\^2\) exceeds 10 g, "
                            r"implausible for a ground motion; are the values "
                            r"in m/s2 \(given as units=\.\.\.\)\?"):
        gm = read_record(path, units="m/s2")
    assert gm.pga == 500.0
    gm = read_record(path, units="cm/s2")  # 0.51 g: no warning
    assert gm.pga == pytest.approx(5.0)


def test_real_records_do_not_warn(records_dir):
    import warnings
    with warnings.catch_warnings():
        warnings.simplefilter("error", ImplausibleRecordWarning)
        for name in ("NIS090.AT2", "RRS228.AT2", "2516b_a.smc"):
            read_record(records_dir / name)
