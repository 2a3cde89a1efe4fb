"""Every documented error of the public API, driven by the table in docs/errors.md.

Each row of the tables in docs/errors.md has an id; TRIGGERS maps each id to
a callable that provokes that error (it gets a temporary directory for the
rows that need files). The test checks the exception (or warning) type
exactly and that the message matches the documented regular expression.
A row without a trigger, or a trigger without a row, fails the suite, so
the table and the code cannot drift apart; and every public function of
``modalctl.__all__`` must appear in at least one row.
"""

from __future__ import annotations

import builtins
import importlib
import inspect
import os
import re
import warnings
from pathlib import Path

import control as ct
import numpy as np
import pytest
import scipy.sparse as sps

import modalctl as mc
import modalctl.io.study_file  # noqa: F401  (study files: not in the facade)
import modalctl.paper.study_report  # noqa: F401
from modalctl import exceptions as exc_module

DOC = Path(__file__).resolve().parents[1] / "docs" / "errors.md"

# | `id` | `function` | condition | `Exception` | `message regex` |
ROW = re.compile(r"^\|\s*`(?P<id>[A-Za-z0-9-]+)`\s*\|\s*`(?P<function>[A-Za-z0-9_.]+)`"
                 r"\s*\|(?P<condition>.*)\|\s*`(?P<type>[A-Za-z]+)`\s*\|"
                 r"\s*`(?P<pattern>[^`]+)`\s*\|\s*$")


def doc_rows() -> dict[str, dict]:
    """The rows of every table of docs/errors.md whose header starts ``| id |``."""
    rows: dict[str, dict] = {}
    header = None  # header line of the table being read
    for lineno, line in enumerate(DOC.read_text(encoding="utf-8").splitlines(), 1):
        if not line.startswith("|"):
            header = None
            continue
        if header is None:
            header = line
            # rows cut off from their table (e.g. by a blank line) would be
            # skipped silently by Markdown and by this parser
            assert not ROW.match(line), (f"docs/errors.md line {lineno}: a row "
                                         f"outside a table (no header line)")
            continue
        if not re.match(r"^\|\s*id\s*\|", header) or re.match(r"^\|[-\s|]+$", line):
            continue
        match = ROW.match(line)
        # a row that does not parse is a broken row, not one to skip
        assert match is not None, \
            f"docs/errors.md line {lineno} is not a valid row: {line!r}"
        row = match.groupdict()
        assert row["id"] not in rows, f"duplicate id {row['id']!r} in docs/errors.md"
        row["lineno"] = lineno
        rows[row["id"]] = row
    return rows


ROWS = doc_rows()


def exception_type(name: str) -> type:
    for space in (exc_module, mc, builtins):
        if hasattr(space, name):
            return getattr(space, name)
    raise AssertionError(f"docs/errors.md names an unknown exception type {name!r}")


# ---------------------------------------------------------------------------
# small models shared by the triggers

M3 = np.diag([1.0, 2.0, 3.0])
K3 = np.array([[2.0, -1.0, 0.0], [-1.0, 2.0, -1.0], [0.0, -1.0, 1.0]])
# fixed-fixed chain, unit masses: mode 1 has a node at DOF 1, modes 0 and 2
# have equal components at DOFs 0 and 2
K_FIXED = np.array([[2.0, -1.0, 0.0], [-1.0, 2.0, -1.0], [0.0, -1.0, 2.0]])
K_FREE = np.array([[1.0, -1.0, 0.0], [-1.0, 2.0, -1.0], [0.0, -1.0, 1.0]])


# The triggers build their objects afresh rather than take conftest's fixtures:
# each is called with tmp_path alone, and a warning it checks must be issued
# inside the call.
def six():
    return mc.examples.six_story()


def undamped3():
    return mc.shear_building(1.0, 1.0, n=3)


def ctrl6():
    return mc.imsc(six(), 1, [57.2, 1.0], 2.0)


def of_ctrl():
    return mc.mimsc(six(), 2, 1e5, 1e5, 0.1)


def of_sensors():
    return mc.sensors(six(), ["a[2]", "a[5]"], 1e-5)


def of_kf():
    return mc.kalman_filter(of_ctrl(), of_sensors(), S0=0.0159, process_noise=1e-3)


def smp_ctrl():
    return mc.mimsc(six(), 1, 1e5, 1e5, 0.1)


def sensors3():
    return mc.sensors(undamped3(), ["a[2]"], 1e-5)


def chain3(damped=True):
    """Unit masses, fixed at both ends: mode 1 is antisymmetric, with a node at
    DOF 1 and no participation in a uniform ground acceleration."""
    return mc.Structure(np.eye(3), K_FIXED,
                        damping=mc.modal_damping(0.02) if damped else None)


def nonsym(n=3):
    A = np.eye(n)
    A[0, 2], A[2, 0] = 1.0, 3.0
    return A


def peer(tmp: Path, body: str, header: str = "NPTS=    4, DT=   .0100 SEC") -> Path:
    path = tmp / "record.AT2"
    path.write_text("PEER NGA STRONG MOTION DATABASE RECORD\n"
                    "Test event, test station\n"
                    "ACCELERATION TIME HISTORY IN UNITS OF G\n"
                    f"{header}\n{body}\n")
    return path


def text_file(tmp: Path, body: str, name: str = "record.txt") -> Path:
    path = tmp / name
    path.write_text(body)
    return path


def peer_bytes(tmp: Path, body: bytes) -> Path:
    path = peer(tmp, "")
    path.write_bytes(path.read_bytes().rstrip(b"\n") + b"\n" + body + b"\n")
    return path


def fifo(tmp: Path, name: str) -> Path:
    import os
    os.mkfifo(tmp / name)
    return tmp / name


def sparse_file(tmp: Path, name: str, size: int) -> Path:
    with open(tmp / name, "wb") as file:
        file.truncate(size)   # no data blocks written
    return tmp / name


SIX_TOML = Path(__file__).resolve().parents[1] / "docs" / "six_story.toml"


def symlink(target: Path, link: Path) -> Path:
    os.symlink(target, link)
    return link


def put(path: Path, text: str | None) -> Path:
    """Create `path` as a file holding `text` (a folder if None)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    if text is None:
        path.mkdir()
    else:
        path.write_text(text)
    return path


def locked(out: Path) -> Path:
    """`out` with the lock of a live run (this process) in it."""
    import json
    import os
    import socket
    out.mkdir()
    (out / ".modalctl.lock").write_text(json.dumps(
        {"pid": os.getpid(), "host": socket.gethostname(), "time": "now"}))
    return out


def saved(tmp: Path) -> Path:
    return mc.save_controller(ctrl6(), tmp / "design.npz")


def tampered(tmp: Path, edit) -> Path:
    """A saved design whose arrays are edited and re-written with a valid checksum."""
    # internal: re-writes a tampered archive with a valid checksum
    from modalctl.io.persistence import _write_archive
    path = saved(tmp)
    with np.load(path, allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files if k != "checksum"}
    edit(arrays)
    _write_archive(path, arrays)
    return path


def rewritten_without_checksum_update(tmp: Path) -> Path:
    path = saved(tmp)
    with np.load(path, allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files}
    arrays["controller.g1"] = arrays["controller.g1"] * (1 + 1e-15)
    np.savez(path, **arrays)
    return path


def truncated(tmp: Path) -> Path:
    path = saved(tmp)
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])
    return path


def corrupted(tmp: Path) -> Path:
    """A saved design with one byte of the stored g1 flipped (zip CRC fails)."""
    path = saved(tmp)
    data = bytearray(path.read_bytes())
    at = data.find(ctrl6().g1.tobytes())
    assert at > 0
    data[at] ^= 0xFF
    path.write_bytes(bytes(data))
    return path


def with_member(tmp: Path, name: str, data: bytes, compress=False) -> Path:
    """A saved design with one more zip member."""
    import zipfile
    path = saved(tmp)
    with zipfile.ZipFile(path, "a", zipfile.ZIP_DEFLATED if compress
                         else zipfile.ZIP_STORED) as zf:
        zf.writestr(name, data)
    return path


def forged_size(tmp: Path) -> Path:
    """A saved design whose central directory claims 4 GB for controller.g1."""
    path = saved(tmp)
    data = bytearray(path.read_bytes())
    name = b"controller.g1.npy"
    at = data.find(b"PK\x01\x02")
    while data[at + 46:at + 46 + len(name)] != name:
        at = data.find(b"PK\x01\x02", at + 1)
    data[at + 20:at + 28] = (0xFFFFFFF0).to_bytes(4, "little") * 2
    path.write_bytes(bytes(data))
    return path


def forged_header(tmp: Path) -> Path:
    """A saved design whose modal.Phi header claims 8 GB."""
    import io
    head = io.BytesIO()
    np.lib.format.write_array_header_1_0(
        head, {"descr": "<f8", "fortran_order": False, "shape": (6, 1 << 27)})
    path = saved(tmp)
    with np.load(path) as z:
        arrays = {k: z[k] for k in z.files if k != "modal.Phi"}
    np.savez(path, **arrays)
    return with_member_at(path, "modal.Phi.npy", head.getvalue() + bytes(48))


def with_member_at(path: Path, name: str, data: bytes) -> Path:
    import zipfile
    with zipfile.ZipFile(path, "a") as zf:
        zf.writestr(name, data)
    return path


def design_toml(tmp: Path, text: str = "", name: str = "MODEL.toml",
                version: str = "format_version = 2\n") -> Path:
    """A small valid design file, with `text` replacing its [structure] table."""
    struct = text or "masses = 1.0\nstiffnesses = 1.0\nfloors = 3\n"
    path = tmp / name
    path.write_text(f"{version}[structure]\n{struct}\n[damping]\nratios = 0.02\n"
                    f"[design]\nmethod = \"mimsc\"\nmodes = [0]\nQ1 = 1.0\n"
                    f"Q2 = 1.0\nR1 = 1.0\n")
    return path


def k_file(tmp: Path, name: str, content=None) -> Path:
    """A design file whose K is the matrix file `name` (written when given)."""
    if isinstance(content, np.ndarray):
        np.save(tmp / name, content)
    elif content is not None:
        (tmp / name).write_text(content)
    return design_toml(tmp, f'masses = 1.0\nK = "{name}"\n')


def saved_kf(tmp: Path) -> Path:
    """A saved design with its Kalman filter (format version 2)."""
    c = ctrl6()
    kf = mc.kalman_filter(c, mc.sensors(six(), ["a[2]", "a[5]"], 1e-5), S0=0.0159)
    return mc.save_controller(c, tmp / "design.npz", estimator=kf)


def tampered_kf(tmp: Path, edit) -> Path:
    """`saved_kf` with its arrays edited and a valid checksum."""
    # internal: a tampered file with a valid checksum needs the archive writer
    from modalctl.io.persistence import _write_archive
    path = saved_kf(tmp)
    with np.load(path, allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files if k != "checksum"}
    edit(arrays)
    _write_archive(path, arrays)
    return path


def tampered_impl(tmp: Path, edit) -> Path:
    """A saved design with implementation options (format version 3), its
    arrays edited and a valid checksum."""
    import json

    # internal: a tampered file with a valid checksum needs the archive writer
    from modalctl.io.persistence import _write_archive
    path = mc.save_controller(ctrl6(), tmp / "design.npz", implementation=dict(
        actuator=mc.first_order_actuator(0.01), delay=0.01, force_limit=1e6))
    with np.load(path, allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files if k != "checksum"}
    meta = json.loads(str(arrays["meta"]))
    edit(arrays, meta["implementation"])
    arrays["meta"] = np.array(json.dumps(meta))
    _write_archive(path, arrays)
    return path


def kf_meta(arrays, **change):
    import json
    meta = json.loads(str(arrays["meta"]))
    meta["estimator"].update(change)
    arrays["meta"] = np.array(json.dumps(meta))


def sensors_toml(tmp: Path, tables: str, struct: str = "") -> Path:
    """`design_toml` with [sensors] / [estimator] tables appended."""
    path = design_toml(tmp, struct)
    path.write_text(path.read_text() + tables)
    return path


STUDY_TOML = """format_version = 2
[structure]
masses = 1.0
stiffnesses = 1.0
floors = 3
[designs.MIMSC]
method = "mimsc"
Q1 = 1.0
Q2 = 1.0
R1 = 1.0
[motions]
synthetic = "white_noise"
count = 2
duration = 2.0
dt = 0.01
"""


def study_toml(tmp: Path, change: tuple = ("", ""), extra: str = "") -> Path:
    """A small valid study file, with `change` (old, new) made and `extra` appended."""
    return put(tmp / "STUDY.toml", STUDY_TOML.replace(*change) + extra)


def one_row_study():
    """A one-row study DataFrame (the report's tables need only its columns)."""
    import pandas as pd
    return pd.DataFrame({"design": ["MIMSC"], "motion": ["m0"], "motion_index": [0],
                         "sample": [0], "peak_drift": [1.0], "peak_force": [1.0],
                         "stable": [True], "time_saturated": [0.0], "error": [""]})


def node_toml(tmp: Path) -> Path:
    """A fixed-fixed 3-DOF chain whose controlled mode 1, [1, 0, -1], has its
    node at the only sensor."""
    path = sensors_toml(tmp, '[sensors]\nchannels = ["a[1]"]\nnoise = 1e-5\n',
                        "masses = 1.0\nK = [[2.0, -1.0, 0.0], [-1.0, 2.0, -1.0], "
                        "[0.0, -1.0, 2.0]]\n")
    path.write_text(path.read_text().replace("modes = [0]", "modes = [1]"))
    return path


def set_version(arrays, key, value):
    arrays[key] = np.array(value)


def lqr_sys(inputs):
    return ct.ss(-np.eye(1), np.ones((1, len(inputs))), np.eye(1),
                 np.zeros((1, len(inputs))), inputs=inputs, outputs=["z[0]"])


def loop_transfer_above_limit():
    with mc.config.override(dense_plant_limit=5):
        mc.loop_transfer(six(), of_ctrl())


def lqr_disagrees():
    """method='lqr' with control.lqr's gain of the second mode 1e-4 off."""
    from unittest import mock
    imsc_module = importlib.import_module("modalctl.design.imsc")
    real, calls = imsc_module.lqr_checked, []

    def off(*args, **kwargs):
        K, res = real(*args, **kwargs)
        calls.append(None)
        return (K * (1 + 1e-4) if len(calls) == 2 else K), res

    with mock.patch.object(imsc_module, "lqr_checked", off):
        mc.imsc(six(), 2, [57.2, 1.0], 2.0, method="lqr")


def gm():
    return mc.GroundMotion(0.01, np.zeros(11))


def sim():
    return mc.simulate(mc.closed_loop(six()), gm())


# ---------------------------------------------------------------------------
# id -> callable(tmp_path) that raises (or warns) as the row documents

def _too_large_implemented():
    with mc.config.override(dense_plant_limit=5):
        mc.closed_loop(mc.examples.six_story(), _mimsc6(), delay=0.01)


def _frame():
    import pandas as pd
    return pd.DataFrame({"design": ["MIMSC"], "peak_drift": [0.01]})


def _mimsc6():
    """MIMSC of modes 0 and 1 of the six-story building (implementation-effect rows)."""
    b = mc.examples.six_story()
    return mc.mimsc(b, 2, 1e5, 1e5, 0.1)


TRIGGERS = {
    # Structure: shapes and types
    "structure-not-square": lambda t: mc.Structure(np.ones((2, 3)), K3),
    "structure-not-2d": lambda t: mc.Structure(np.ones((2, 2, 2)), K3),
    "structure-none": lambda t: mc.Structure(M3, None),
    "structure-not-numeric": lambda t: mc.Structure("abc", K3),
    "structure-complex": lambda t: mc.Structure(M3 + 1j, K3),
    "structure-empty": lambda t: mc.Structure(np.zeros((0, 0)), np.zeros((0, 0))),
    "structure-size-mismatch": lambda t: mc.Structure(M3, np.eye(2)),
    # Structure: values
    "structure-nan": lambda t: mc.Structure(np.diag([1.0, np.nan, 1.0]), K3),
    "structure-inf-sparse": lambda t: mc.Structure(
        M3, sps.csr_matrix(np.diag([1.0, np.inf, 1.0]))),
    "structure-not-symmetric": lambda t: mc.Structure(nonsym(), K3),
    "structure-mass-negative": lambda t: mc.Structure(np.diag([1.0, -1.0, 1.0]), K3),
    "structure-mass-zero": lambda t: mc.Structure(np.diag([1.0, 0.0, 1.0]), K3),
    "structure-mass-indefinite": lambda t: mc.Structure(
        np.array([[1.0, 2.0, 0.0], [2.0, 1.0, 0.0], [0.0, 0.0, 1.0]]), K3),
    "structure-stiffness-indefinite": lambda t: mc.Structure(M3, -K3),
    "structure-stiffness-indefinite-sparse": lambda t: mc.Structure(
        sps.identity(3, format="csr"), sps.csr_matrix(-K3)),
    "structure-damping-indefinite": lambda t: mc.Structure(M3, K3, C=-np.eye(3)),
    "structure-damping-both": lambda t: mc.Structure(
        M3, K3, C=np.eye(3), damping=mc.modal_damping(0.02)),
    "structure-damping-type": lambda t: mc.Structure(M3, K3, damping=0.02),
    "structure-D-rows": lambda t: mc.Structure(M3, K3, D=np.eye(2)),
    "structure-D-no-columns": lambda t: mc.Structure(M3, K3, D=np.zeros((3, 0))),
    "structure-D-rank": lambda t: mc.Structure(M3, K3, D=np.ones((3, 2))),
    "structure-D-sparse": lambda t: mc.Structure(M3, K3, D=sps.identity(3)),
    "structure-r-length": lambda t: mc.Structure(M3, K3, r=[1.0, 1.0]),
    "structure-r-nan": lambda t: mc.Structure(M3, K3, r=[1.0, np.nan, 1.0]),
    "structure-names-length": lambda t: mc.Structure(M3, K3, dof_names=["a"]),
    "structure-names-str": lambda t: mc.Structure(M3, K3, dof_names="abc"),
    "structure-too-many-ratios": lambda t: mc.Structure(
        np.eye(2), np.diag([1.0, 2.0]), damping=mc.modal_damping([0.01, 0.02, 0.03])),
    "structure-mass-subnormal": lambda t: mc.shear_building(1e-320, 1.0, n=3),
    "structure-scale-range": lambda t: mc.shear_building(1e-300, 1e300, n=3),
    # damping specifications
    "modal-damping-one": lambda t: mc.modal_damping(1.0),
    "modal-damping-negative": lambda t: mc.modal_damping([0.02, -0.1]),
    "modal-damping-nan": lambda t: mc.modal_damping(np.nan),
    "modal-damping-not-numeric": lambda t: mc.modal_damping("five percent"),
    "modal-damping-class": lambda t: mc.ModalDamping([2.0]),
    "modal-damping-too-few": lambda t: mc.modal_analysis(
        mc.Structure(M3, K3, damping=mc.modal_damping([0.01, 0.02]))),
    "rayleigh-ratio": lambda t: mc.rayleigh_damping(1.5),
    "rayleigh-coefficient-negative": lambda t: mc.rayleigh_damping(a0=-1.0),
    "rayleigh-class-negative": lambda t: mc.RayleighDamping(a0=-1.0, a1=0.0),
    "rayleigh-both": lambda t: mc.rayleigh_damping(0.02, a0=1.0),
    "rayleigh-neither": lambda t: mc.rayleigh_damping(),
    "rayleigh-same-modes": lambda t: mc.rayleigh_damping(0.02, modes=(1, 1)),
    "rayleigh-anchor-range": lambda t: mc.Structure(
        M3, K3, damping=mc.rayleigh_damping(0.02, modes=(0, 5))),
    "rayleigh-rigid-body": lambda t: mc.Structure(
        np.eye(3), K_FREE, damping=mc.rayleigh_damping(0.02)),
    "rayleigh-negative-fit": lambda t: mc.examples.six_story(
        damping=mc.rayleigh_damping([0.05, 0.001])),
    "rayleigh-modes-type": lambda t: mc.rayleigh_damping(0.02, modes=(0, 2.5)),
    "rayleigh-class-missing": lambda t: mc.RayleighDamping(a0=1.0),
    "rayleigh-class-type": lambda t: mc.RayleighDamping(a0="x"),
    "rayleigh-class-anchors": lambda t: mc.RayleighDamping(anchors=(0, 1)),
    # shear buildings and actuator layouts
    "shear-mass-nonpositive": lambda t: mc.shear_building([1.0, -1.0], [1.0, 1.0]),
    "shear-stiffness-zero": lambda t: mc.shear_building(1.0, 0.0, n=3),
    "shear-stiffness-nan": lambda t: mc.shear_building(1.0, np.nan, n=3),
    "shear-n-missing": lambda t: mc.shear_building(1.0, 1.0),
    "shear-n-invalid": lambda t: mc.shear_building(1.0, 1.0, n=0),
    "shear-sizes": lambda t: mc.shear_building([1.0, 1.0], [1.0, 1.0, 1.0]),
    "shear-actuators": lambda t: mc.shear_building(1.0, 1.0, n=3, actuators="roof"),
    "shear-damping-ratio": lambda t: mc.shear_building(1.0, 1.0, n=3, damping=0.05),
    "shear-masses-type": lambda t: mc.shear_building(["a", "b"], 1),
    "floors-range": lambda t: mc.floor_actuators(3, [5]),
    "floors-repeated": lambda t: mc.floor_actuators(3, [0, 0]),
    "floors-empty": lambda t: mc.floor_actuators(3, []),
    "floors-non-integer": lambda t: mc.floor_actuators(3, [0.5]),
    "floors-n": lambda t: mc.floor_actuators(-1),
    "floors-n-type": lambda t: mc.floor_actuators("3"),
    "floors-bool": lambda t: mc.floor_actuators(3, [True]),
    "stories-range": lambda t: mc.interstory_actuators(3, [3]),
    # modal analysis and plants
    "modal-not-structure": lambda t: mc.modal_analysis(np.eye(3)),
    "modal-n-modes-range": lambda t: mc.modal_analysis(six(), 7),
    "modal-n-modes-type": lambda t: mc.modal_analysis(six(), 2.0),
    "modal-normalization": lambda t: mc.modal_analysis(six(), normalization="norm"),
    "modal-solver": lambda t: mc.modal_analysis(six(), solver="qr"),
    "plant-not-structure": lambda t: mc.plant(np.eye(3)),
    "plant-too-large": lambda t: mc.plant(mc.shear_building(1.0, 1.0, n=5001)),
    "plant-name": lambda t: mc.plant(six(), name=3),
    "modal-plant-type": lambda t: mc.modal_plant(six()),
    "modal-plant-modes": lambda t: mc.modal_plant(mc.modal_analysis(six()), [9]),
    # output feedback
    "sensors-structure": lambda t: mc.sensors(np.eye(3), ["a[0]"], 1e-4),
    "sensors-channel-type": lambda t: mc.sensors(six(), [0], 1e-4),
    "sensors-channels-empty": lambda t: mc.sensors(six(), [], 1e-4),
    "sensors-channel-group": lambda t: mc.sensors(six(), ["u[0]"], 1e-4),
    "sensors-channel-bare": lambda t: mc.sensors(six(), ["a"], 1e-4),
    "sensors-channel-range": lambda t: mc.sensors(six(), ["a[6]"], 1e-4),
    "sensors-noise-negative": lambda t: mc.sensors(six(), ["a[0]"], -1e-4),
    "sensors-noise-nan": lambda t: mc.sensors(six(), ["a[0]", "a[5]"], [1e-4, np.nan]),
    "sensors-noise-count": lambda t: mc.sensors(six(), ["a[0]", "a[5]"], [1e-4] * 3),
    "sensors-noise-type": lambda t: mc.sensors(six(), ["a[0]"], "1e-4"),
    "noise-samples-count": lambda t: of_sensors().noise_samples(-1, 0.01),
    "noise-samples-dt": lambda t: of_sensors().noise_samples(10, 0.0),
    "noise-samples-dt-type": lambda t: of_sensors().noise_samples(10, "x"),
    "psd-density": lambda t: mc.psd_from_datasheet(1.0, density="one-sided"),
    "psd-negative": lambda t: mc.psd_from_datasheet(-1.0),
    "psd-type": lambda t: mc.psd_from_datasheet("1e-4"),
    # implementation effects
    "implemented-delay-negative": lambda t: mc.closed_loop(
        mc.examples.six_story(), _mimsc6(), delay=-0.01),
    "implemented-delay-type": lambda t: mc.closed_loop(
        mc.examples.six_story(), _mimsc6(), delay="0.01"),
    "implemented-pade-order": lambda t: mc.closed_loop(
        mc.examples.six_story(), _mimsc6(), delay=0.01, pade_order=0),
    "implemented-force-limit": lambda t: mc.closed_loop(
        mc.examples.six_story(), _mimsc6(), force_limit=0.0),
    "implemented-force-limit-count": lambda t: mc.closed_loop(
        mc.examples.six_story(), _mimsc6(), force_limit=[1e5, 1e5]),
    "implemented-force-limit-type": lambda t: mc.closed_loop(
        mc.examples.six_story(), _mimsc6(), force_limit="1e5"),
    "implemented-actuator-size": lambda t: mc.closed_loop(
        mc.examples.six_story(), _mimsc6(), actuator=mc.first_order_actuator([0.01, 0.02])),
    "implemented-actuator-unstable": lambda t: mc.closed_loop(
        mc.examples.six_story(), _mimsc6(), actuator=ct.tf([1.0], [1.0, -1.0])),
    "implemented-actuator-improper": lambda t: mc.closed_loop(
        mc.examples.six_story(), _mimsc6(), actuator=ct.tf([1.0, 0.0, 1.0], [1.0, 1.0])),
    "implemented-actuator-discrete": lambda t: mc.closed_loop(
        mc.examples.six_story(), _mimsc6(),
        actuator=ct.ss([[0.5]], [[0.5]], [[1.0]], [[0.0]], dt=0.01)),
    "implemented-actuator-type": lambda t: mc.closed_loop(
        mc.examples.six_story(), _mimsc6(), actuator=0.01),
    "implemented-too-large": lambda t: _too_large_implemented(),
    "implemented-substeps": lambda t: mc.closed_loop(
        mc.examples.six_story(), _mimsc6(), delay=0.002).time_response(
        np.arange(5) * 0.01, np.zeros(5), substeps=2),
    "implemented-substeps-type": lambda t: mc.closed_loop(
        mc.examples.six_story(), _mimsc6(), delay=0.002).time_response(
        np.arange(5) * 0.01, np.zeros(5), substeps=0),
    "warn-implemented-actuator-gain": lambda t: mc.closed_loop(
        mc.examples.six_story(), _mimsc6(), actuator=ct.tf([2.0], [0.01, 1.0])),
    "warn-implemented-unstable": lambda t: mc.closed_loop(
        mc.examples.six_story(), mc.mimsc(mc.examples.six_story(), 3, 1e7, 1e7, 1e-4),
        delay=0.05),
    "saturated-batch-inputs": lambda t: mc.closed_loop(
        six(), of_ctrl(), estimator=mc.kalman_filter(of_ctrl(), of_sensors(), S0=0.0159),
        method="modal", force_limit=1e5).batch_response(
            np.arange(201) * 0.01, np.zeros((2, 1, 201))),
    "warn-simulate-mode-truncation": lambda t: mc.simulate(mc.closed_loop(
        mc.shear_building(1e5, 1e8, n=40), method="modal", n_modes=5),
        mc.band_limited_white_noise(0.0159, 10.0, 2.0, 0.01, seed=0)),
    "warn-saturated-analysis": lambda t: mc.closed_loop(
        mc.examples.six_story(), _mimsc6(), force_limit=1e5,
        actuator=mc.first_order_actuator(0.01)).poles(),
    "actuator-tau": lambda t: mc.first_order_actuator(0.0),
    "actuator-tau-type": lambda t: mc.first_order_actuator("0.01"),
    "actuator-tau-shape": lambda t: mc.first_order_actuator([[0.01, 0.02]]),
    "plant-sensors-type": lambda t: mc.plant(six(), sensors=["a[0]"]),
    "plant-sensors-size": lambda t: mc.plant(six(), sensors=sensors3()),
    "modal-plant-sensors-size": lambda t: mc.modal_plant(mc.modal_analysis(six()),
                                                         sensors=sensors3()),
    "kalman-controller": lambda t: mc.kalman_filter("c", of_sensors(), S0=0.0159),
    "kalman-sensors-type": lambda t: mc.kalman_filter(of_ctrl(), ["a[5]"], S0=0.0159),
    "kalman-sensors-size": lambda t: mc.kalman_filter(of_ctrl(), sensors3(), S0=0.0159),
    "kalman-zero-noise": lambda t: mc.kalman_filter(
        of_ctrl(), mc.sensors(six(), ["a[2]", "a[5]"], [1e-5, 0.0]), S0=0.0159),
    "kalman-node": lambda t: mc.kalman_filter(
        mc.mimsc(chain3(), [0, 1], 1.0, 1.0, 0.1), mc.sensors(chain3(), ["a[1]"], 1e-4),
        S0=0.0159, process_noise=1e-3),
    "kalman-undamped-unexcited": lambda t: mc.kalman_filter(
        mc.mimsc(chain3(damped=False), [0, 1], 1.0, 1.0, 0.1),
        mc.sensors(chain3(damped=False), ["a[0]"], 1e-4), S0=0.0159),
    "kalman-S0-negative": lambda t: mc.kalman_filter(of_ctrl(), of_sensors(), S0=-1.0),
    "kalman-S0-type": lambda t: mc.kalman_filter(of_ctrl(), of_sensors(), S0="x"),
    "kalman-no-process-noise": lambda t: mc.kalman_filter(of_ctrl(), of_sensors(), S0=0.0),
    "kalman-process-noise-negative": lambda t: mc.kalman_filter(
        of_ctrl(), of_sensors(), S0=0.0159, process_noise=-1e-3),
    "kalman-process-noise-count": lambda t: mc.kalman_filter(
        of_ctrl(), of_sensors(), S0=0.0159, process_noise=[1e-3] * 3),
    "kalman-process-noise-type": lambda t: mc.kalman_filter(
        of_ctrl(), of_sensors(), S0=0.0159, process_noise="x"),
    "kalman-extra-controlled": lambda t: mc.kalman_filter(
        of_ctrl(), of_sensors(), S0=0.0159, extra_modes=[1]),
    "kalman-extra-range": lambda t: mc.kalman_filter(
        of_ctrl(), of_sensors(), S0=0.0159, extra_modes=[6]),
    "modal-filter-controller": lambda t: mc.modal_filter(None, of_sensors()),
    "modal-filter-sensors-size": lambda t: mc.modal_filter(of_ctrl(), sensors3()),
    "modal-filter-acceleration": lambda t: mc.modal_filter(
        of_ctrl(), mc.sensors(six(), ["z[5]", "z[3]", "v[5]", "v[3]", "a[5]"], 0.0)),
    "modal-filter-too-few": lambda t: mc.modal_filter(
        of_ctrl(), mc.sensors(six(), ["z[5]", "v[5]", "v[3]"], 0.0)),
    "modal-filter-too-few-velocity": lambda t: mc.modal_filter(
        of_ctrl(), mc.sensors(six(), ["z[5]", "drift[2]", "v[5]"], 0.0)),
    "modal-filter-rank": lambda t: mc.modal_filter(
        of_ctrl(), mc.sensors(six(), ["z[5]", "z[5]", "v[5]", "v[3]"], 0.0)),
    "modal-filter-node": lambda t: mc.modal_filter(
        mc.mimsc(chain3(), [1], 1.0, 1.0, 0.1), mc.sensors(chain3(), ["z[1]", "v[0]"], 0.0)),
    "output-feedback-controller": lambda t: mc.output_feedback(of_kf(), of_kf()),
    "output-feedback-estimator": lambda t: mc.output_feedback(of_ctrl(), None),
    "output-feedback-other-controller": lambda t: mc.output_feedback(
        mc.mimsc(six(), 2, 1e5, 1e5, 0.2), of_kf()),
    "output-feedback-prefix": lambda t: mc.output_feedback(of_ctrl(), of_kf(), outputs="u[0]"),
    "output-feedback-prefix-plant": lambda t: mc.output_feedback(of_ctrl(), of_kf(),
                                                                 outputs="y"),
    "feedback-block-prefix": lambda t: of_ctrl().feedback_block(outputs=""),
    "feedback-block-prefix-plant": lambda t: of_ctrl().feedback_block(outputs="z"),
    "closed-loop-estimator-no-controller": lambda t: mc.closed_loop(six(), None,
                                                                    estimator=of_kf()),
    "closed-loop-estimator-other": lambda t: mc.closed_loop(six(), ctrl6(), estimator=of_kf()),
    "closed-loop-estimator-type": lambda t: mc.closed_loop(six(), of_ctrl(),
                                                           estimator=np.eye(2)),
    "warn-closed-loop-estimator-unstable": lambda t: mc.closed_loop(
        mc.Structure(six().M, six().K, C=six().C, D=-np.eye(6)), of_ctrl(),
        estimator=of_kf(), method="direct"),
    # sampled controllers
    "sampled-time-nonpositive": lambda t: mc.closed_loop(six(), smp_ctrl(), sample_time=0.0),
    "sampled-time-inf": lambda t: mc.closed_loop(six(), smp_ctrl(), sample_time=np.inf),
    "sampled-time-type": lambda t: mc.closed_loop(six(), smp_ctrl(), sample_time="0.01"),
    "sampled-too-slow": lambda t: mc.closed_loop(six(), smp_ctrl(), sample_time=0.5),
    "sampled-no-controller": lambda t: mc.closed_loop(six(), None, sample_time=0.01),
    "sampled-computation-delay-alone": lambda t: mc.closed_loop(six(), smp_ctrl(),
                                                                computation_delay=True),
    "sampled-computation-delay-type": lambda t: mc.closed_loop(
        six(), smp_ctrl(), sample_time=0.01, computation_delay="yes"),
    "sampled-force-limit-value": lambda t: mc.closed_loop(six(), smp_ctrl(),
                                                          sample_time=0.01,
                                                          force_limit=0.0),
    "warn-sampled-saturated-analysis": lambda t: mc.closed_loop(
        six(), smp_ctrl(), sample_time=0.01, force_limit=1e5).poles(),
    "sampled-modal": lambda t: mc.closed_loop(six(), smp_ctrl(), sample_time=0.01,
                                              method="modal"),
    "sampled-incommensurate": lambda t: mc.closed_loop(
        six(), smp_ctrl(), sample_time=0.003).time_response(np.arange(500) * 0.002,
                                                             np.zeros(500)),
    "sampled-incommensurate-simulate": lambda t: mc.simulate(
        mc.closed_loop(six(), smp_ctrl(), sample_time=0.003),
        mc.band_limited_white_noise(0.0159, 10.0, 1.0, 0.01, seed=0)),
    "sampled-grid": lambda t: mc.closed_loop(six(), smp_ctrl(), sample_time=0.01
                                             ).time_response([0.0, 0.01, 0.03], np.zeros(3)),
    "sampled-inputs-shape": lambda t: mc.closed_loop(six(), smp_ctrl(), sample_time=0.01
                                                     ).time_response(np.arange(100) * 0.01,
                                                                     np.zeros(50)),
    "warn-sampled-samples": lambda t: mc.closed_loop(six(), smp_ctrl(), sample_time=0.1),
    "warn-sampled-aliasing": lambda t: mc.closed_loop(six(), smp_ctrl(), sample_time=0.06),
    "warn-sampled-unstable": lambda t: mc.closed_loop(
        six(), mc.mimsc(six(), 1, 1e8, 1e7, 0.1), sample_time=0.14),
    # controlled modes
    "modes-range": lambda t: mc.imsc(six(), [6], [1.0, 1.0], 1.0),
    "modes-negative": lambda t: mc.imsc(six(), [-1], [1.0, 1.0], 1.0),
    "modes-repeated": lambda t: mc.imsc(six(), [0, 0], [1.0, 1.0], 1.0),
    "modes-count": lambda t: mc.imsc(six(), 7, [1.0, 1.0], 1.0),
    "modes-type": lambda t: mc.imsc(six(), [0.5], [1.0, 1.0], 1.0),
    "modes-inf": lambda t: mc.imsc(six(), [np.inf], [1.0, 1.0], 1.0),
    "modes-empty": lambda t: mc.mimsc(six(), [], 1.0, 1.0, 0.1),
    # IMSC weights and options
    "imsc-Q-shape": lambda t: mc.imsc(six(), 1, [1.0, 1.0, 1.0], 1.0),
    "imsc-Q-type": lambda t: mc.imsc(six(), 1, "diag", 1.0),
    "imsc-Q-complex": lambda t: mc.imsc(six(), 1, np.array([1.0 + 0j, 1.0]), 1.0),
    "imsc-Q-not-symmetric": lambda t: mc.imsc(six(), 1, [[1.0, 1.0], [0.0, 1.0]], 1.0,
                                              method="lqr"),
    "imsc-Q-ambiguous": lambda t: mc.imsc(six(), 2, [[5.0, 1.0], [3.0, 1.0]], 2.0),
    "imsc-Q-indefinite": lambda t: mc.imsc(six(), 1, [[1.0, 2.0], [2.0, 1.0]], 1.0,
                                           method="lqr"),
    "imsc-Q-nan": lambda t: mc.imsc(six(), 1, [np.nan, 1.0], 1.0),
    "imsc-Q-offdiagonal": lambda t: mc.imsc(six(), 1, [[2.0, 1.0], [1.0, 2.0]], 1.0),
    "imsc-R-nonpositive": lambda t: mc.imsc(six(), 1, [1.0, 1.0], 0.0),
    "imsc-R-inf": lambda t: mc.imsc(six(), 1, [1.0, 1.0], np.inf),
    "imsc-R-type": lambda t: mc.imsc(six(), 1, [1.0, 1.0], "2"),
    "imsc-R-bool": lambda t: mc.imsc(six(), 1, [1.0, 1.0], True),
    "imsc-R-length": lambda t: mc.imsc(six(), 2, [1.0, 1.0], [1.0, 1.0, 1.0]),
    "imsc-method": lambda t: mc.imsc(six(), 1, [1.0, 1.0], 1.0, method="care"),
    "imsc-allocation": lambda t: mc.imsc(six(), 1, [1.0, 1.0], 1.0, allocation="lsq"),
    "imsc-weight-missing": lambda t: mc.imsc(six(), 1, [1.0, 1.0], 1.0,
                                             allocation="weighted"),
    "imsc-weight-unused": lambda t: mc.imsc(six(), 1, [1.0, 1.0], 1.0,
                                            weight=np.eye(6)),
    "imsc-weight-indefinite": lambda t: mc.imsc(six(), 1, [1.0, 1.0], 1.0,
                                                allocation="weighted",
                                                weight=-np.eye(6)),
    "imsc-weight-singular": lambda t: mc.imsc(six(), 1, [1.0, 1.0], 1.0,
                                              allocation="weighted",
                                              weight=np.diag([1.0] * 5 + [0.0])),
    "imsc-structure-type": lambda t: mc.imsc(np.eye(3), 1, [1.0, 1.0], 1.0),
    "imsc-normalization-mismatch": lambda t: mc.imsc(
        mc.modal_analysis(six()), 1, [1.0, 1.0], 1.0, normalization="mass"),
    # designs that cannot be made
    "design-m-less-than-R": lambda t: mc.imsc(mc.examples.six_story(actuators=[0]),
                                              2, [1.0, 1.0], 1.0),
    "design-actuator-at-node": lambda t: mc.imsc(
        mc.Structure(np.eye(3), K_FIXED, D=[[0.0], [1.0], [0.0]],
                     damping=mc.modal_damping(0.02)), [1], [1.0, 1.0], 1.0),
    "design-modes-indistinguishable": lambda t: mc.mimsc(
        mc.Structure(np.eye(3), K_FIXED, D=[[1.0, 0.0], [0.0, 0.0], [0.0, 1.0]],
                     damping=mc.modal_damping(0.02)), [0, 2], 1.0, 1.0, 1.0),
    "design-marginally-stable": lambda t: mc.imsc(undamped3(), 1, [0.0, 0.0], 1.0),
    "design-unstable-rigid": lambda t: mc.imsc(
        mc.Structure(np.eye(2), [[1.0, -1.0], [-1.0, 1.0]]), 1, [0.0, 1.0], 1.0,
        method="lqr"),
    "design-gain-overflow": lambda t: mc.imsc(six(), 1, [1e300, 1e300], 1e-300),
    "design-lqr-inaccurate": lambda t: lqr_disagrees(),
    "mimsc-marginally-stable": lambda t: mc.mimsc(undamped3(), 1, 0.0, 0.0, 0.1),
    # MIMSC weights and options
    "mimsc-Q-negative": lambda t: mc.mimsc(six(), 1, -1.0, 1.0, 0.1),
    "mimsc-Q-length": lambda t: mc.mimsc(six(), 2, [1.0, 2.0, 3.0], 1.0, 0.1),
    "mimsc-Q-complex": lambda t: mc.mimsc(six(), 1, 1.0, np.array([1.0 + 0j]), 0.1),
    "mimsc-R1-bool": lambda t: mc.mimsc(six(), 1, 1.0, 1.0, True),
    "mimsc-strict-type": lambda t: mc.mimsc(six(), 1, 1.0, 1.0, 0.1, strict="yes"),
    "mimsc-Q-nan": lambda t: mc.mimsc(six(), 1, 1.0, np.nan, 0.1),
    "mimsc-R1-nonpositive": lambda t: mc.mimsc(six(), 1, 1.0, 1.0, 0.0),
    "mimsc-R1-type": lambda t: mc.mimsc(six(), 1, 1.0, 1.0, [0.1, 0.2]),
    "mimsc-R1-nan": lambda t: mc.mimsc(six(), 1, 1.0, 1.0, np.nan),
    "mimsc-method": lambda t: mc.mimsc(six(), 1, 1.0, 1.0, 0.1, method="care"),
    "mimsc-strict": lambda t: mc.mimsc(mc.examples.six_story(actuators=[0, 5]), 1,
                                       1.0, 1.0, 0.1, strict=True),
    # closed loops and spillover
    "closed-loop-structure": lambda t: mc.closed_loop(3, ctrl6()),
    "closed-loop-controller": lambda t: mc.closed_loop(six(), "IMSC"),
    "closed-loop-mismatch": lambda t: mc.closed_loop(undamped3(), ctrl6()),
    "closed-loop-method": lambda t: mc.closed_loop(six(), ctrl6(), method="fast"),
    "closed-loop-too-large": lambda t: mc.closed_loop(mc.shear_building(1.0, 1.0, n=5001),
                                                      method="direct"),
    "closed-loop-name": lambda t: mc.closed_loop(six(), None, name=3),
    "closed-loop-modal-only": lambda t: mc.closed_loop(six(), None, method="direct",
                                                       n_modes=3),
    # modal closed loops
    "modal-cl-structure": lambda t: mc.modal_closed_loop(3, ctrl6()),
    "modal-cl-controller": lambda t: mc.modal_closed_loop(six(), "IMSC"),
    "modal-cl-mismatch": lambda t: mc.modal_closed_loop(undamped3(), ctrl6()),
    "modal-cl-name": lambda t: mc.modal_closed_loop(six(), None, name=3),
    "modal-cl-static-type": lambda t: mc.modal_closed_loop(six(), None,
                                                           static_correction="yes"),
    "modal-cl-n-modes-type": lambda t: mc.modal_closed_loop(six(), None, n_modes=2.5),
    "modal-cl-n-modes-range": lambda t: mc.modal_closed_loop(six(), None, n_modes=7),
    "modal-cl-n-modes-short": lambda t: mc.modal_closed_loop(
        six(), mc.imsc(six(), 2, [57.2, 1.0], 2.0), n_modes=1),
    "modal-cl-singular-k": lambda t: mc.modal_closed_loop(
        mc.Structure(np.eye(3), K_FREE, damping=mc.modal_damping(0.02)), None, n_modes=2),
    "modal-cl-outputs-bytes": lambda t: mc.modal_closed_loop(six(), None).h2_norm(b"z"),
    "modal-cl-singular-sparse-k": lambda t: mc.modal_closed_loop(
        mc.Structure(sps.eye(3, format="csr"), sps.csr_matrix(K_FREE),
                     damping=mc.modal_damping(0.02)), None, n_modes=2),
    "modal-cl-outputs-type": lambda t: mc.modal_closed_loop(six(), None, outputs=[3]),
    "modal-cl-outputs-empty": lambda t: mc.modal_closed_loop(six(), None, outputs=[]),
    "modal-cl-output-unknown": lambda t: mc.modal_closed_loop(six(), None).forced_response(
        [0.0, 0.01], [0.0, 0.0], outputs="x[1]"),
    "modal-cl-output-range": lambda t: mc.modal_closed_loop(six(), None).frequency_response(
        [1.0], outputs="u[6]"),
    "modal-cl-output-index": lambda t: mc.modal_closed_loop(
        six(), None, outputs="z").output_index("v[0]"),
    "modal-cl-time-grid": lambda t: mc.modal_closed_loop(six(), None).forced_response(
        [0.0, 0.01, 0.03], [0.0, 0.0, 0.0]),
    "modal-cl-time-short": lambda t: mc.modal_closed_loop(six(), None).forced_response(
        [0.0], [0.0]),
    "modal-cl-ag-shape": lambda t: mc.modal_closed_loop(six(), None).forced_response(
        [0.0, 0.01, 0.02], [0.0, 0.0]),
    "modal-cl-ag-nan": lambda t: mc.modal_closed_loop(six(), None).forced_response(
        [0.0, 0.01], [0.0, np.nan]),
    "modal-cl-t-type": lambda t: mc.modal_closed_loop(six(), None).forced_response(
        ["0", "0.01"], [0.0, 0.0]),
    "modal-cl-ag-type": lambda t: mc.modal_closed_loop(six(), None).forced_response(
        np.arange(100) * 0.01, ["a"] * 100),
    "modal-cl-ag-ragged": lambda t: mc.modal_closed_loop(six(), None).forced_response(
        [0.0, 0.01], [[0.0], [0.0, 1.0]]),
    "modal-cl-omega-type": lambda t: mc.modal_closed_loop(six(), None).frequency_response(
        [1j, 2j]),
    "modal-cl-omega": lambda t: mc.modal_closed_loop(six(), None).frequency_response(
        [0.0, 1.0]),
    "modal-cl-S0": lambda t: mc.modal_closed_loop(six(), None).covariance(S0=-1.0),
    "modal-cl-S0-type": lambda t: mc.modal_closed_loop(six(), None).rms(S0="a"),
    "modal-cl-S0-bool": lambda t: mc.modal_closed_loop(six(), None).covariance(S0=True),
    "modal-cl-not-stable": lambda t: mc.modal_closed_loop(undamped3(), None).covariance(
        S0=1.0),
    "h2-norm-modal-type": lambda t: mc.h2_norm(np.eye(2)),
    "h2-norm-modal-output": lambda t: mc.h2_norm(lqr_sys(["u[0]"]), ["x"]),
    "as-closed-loop-type": lambda t: mc.as_closed_loop("loop"),
    "h2-table-not-stable": lambda t: mc.h2_table(
        {"free": mc.closed_loop(undamped3(), method="modal")}, ["z[0]"], S0=1.0),
    "spillover-S0": lambda t: mc.spillover(six(), ctrl6(), -1.0),
    "spillover-f-max": lambda t: mc.spillover(six(), ctrl6(), 0.0159, f_max=0.0),
    "spillover-n-modes": lambda t: mc.spillover(six(), ctrl6(), 0.0159, n_modes=1),
    # configuration
    "config-key-unknown": lambda t: mc.config.override(spillover_warning=1.0).__enter__(),
    "config-defaults-unknown": lambda t: mc.config.defaults["x"],
    "config-defaults-delete": lambda t: mc.config.defaults.__delitem__(
        "spillover_warning_index"),
    "config-value-type": lambda t: mc.config.override(spillover_warning_index="1").__enter__(),
    "config-value-range": lambda t: mc.config.override(spillover_warning_index=-1).__enter__(),
    "config-value-int-type": lambda t: mc.config.override(all_modes_limit=1.5).__enter__(),
    "config-value-int-range": lambda t: mc.config.override(default_modes=0).__enter__(),
    "config-value-positive": lambda t: mc.config.override(dense_preference=0.0).__enter__(),
    "spillover-n-modes-type": lambda t: mc.spillover(six(), ctrl6(), 0.0159, n_modes=2.5),
    "spillover-controller": lambda t: mc.spillover(six(), None, 0.0159),
    "spillover-mismatch": lambda t: mc.spillover(undamped3(), ctrl6(), 0.0159),
    "spillover-not-stable": lambda t: mc.spillover(
        undamped3(), mc.imsc(undamped3(), 1, [1.0, 1.0], 1.0), 0.0159),
    "spillover-estimator-type": lambda t: mc.spillover(six(), ctrl6(), 0.0159,
                                                       estimator="kalman"),
    "spillover-estimator-controller": lambda t: mc.spillover(
        six(), ctrl6(), 0.0159, estimator=mc.kalman_filter(
            mc.imsc(six(), 2, [57.2, 1.0], 2.0), mc.sensors(six(), ["a[5]"], 1e-6),
            S0=0.0159)),
    "spillover-estimator-modes": lambda t: mc.spillover(
        six(), ctrl6(), 0.0159, n_modes=2, estimator=mc.kalman_filter(
            ctrl6(), mc.sensors(six(), ["a[5]"], 1e-6), S0=0.0159, extra_modes=[3])),
    # robustness: loop transfer and margins
    "loop-transfer-structure": lambda t: mc.loop_transfer("six", of_ctrl()),
    "loop-transfer-controller": lambda t: mc.loop_transfer(six(), None),
    "loop-transfer-mismatch": lambda t: mc.loop_transfer(
        mc.shear_building(1e5, 1e8, n=3), of_ctrl()),
    "loop-transfer-name": lambda t: mc.loop_transfer(six(), of_ctrl(), name=3),
    "loop-transfer-delay": lambda t: mc.loop_transfer(six(), of_ctrl(), delay=-1.0),
    "loop-transfer-pade-order": lambda t: mc.loop_transfer(six(), of_ctrl(), delay=0.01,
                                                           pade_order=0),
    "loop-transfer-actuator-size": lambda t: mc.loop_transfer(
        six(), of_ctrl(), actuator=mc.first_order_actuator([0.01, 0.02])),
    "loop-transfer-sample-time": lambda t: mc.loop_transfer(six(), of_ctrl(),
                                                            sample_time=0.0),
    "loop-transfer-sample-time-type": lambda t: mc.loop_transfer(six(), of_ctrl(),
                                                                 sample_time="1 ms"),
    "loop-transfer-computation-delay": lambda t: mc.loop_transfer(
        six(), of_ctrl(), computation_delay=True),
    "loop-transfer-computation-delay-type": lambda t: mc.loop_transfer(
        six(), of_ctrl(), sample_time=1e-3, computation_delay=1),
    "loop-transfer-sampled-too-slow": lambda t: mc.loop_transfer(
        six(), of_ctrl(), estimator=of_kf(), sample_time=0.05),
    "loop-transfer-estimator-controller": lambda t: mc.loop_transfer(
        six(), mc.mimsc(six(), 1, 1e5, 1e5, 0.1), estimator=of_kf()),
    "loop-transfer-too-large": lambda t: loop_transfer_above_limit(),
    "disk-margins-loop-options": lambda t: mc.disk_margins(ct.tf([1.0], [1.0, 1.0]),
                                                           of_ctrl()),
    "disk-margins-not-square": lambda t: mc.disk_margins(
        ct.ss([[-1.0]], [[1.0, 1.0]], [[1.0]], [[0.0, 0.0]])),
    "disk-margins-unstable": lambda t: mc.disk_margins(ct.tf([0.5], [1.0, -1.0])),
    "disk-margins-omega": lambda t: mc.disk_margins(ct.tf([1.0], [1.0, 1.0]),
                                                    omega=[-1.0, 1.0]),
    "disk-margins-omega-shape": lambda t: mc.disk_margins(ct.tf([1.0], [1.0, 1.0]),
                                                          omega=[[1.0, 2.0]]),
    "disk-margins-omega-type": lambda t: mc.disk_margins(ct.tf([1.0], [1.0, 1.0]),
                                                         omega="fine"),
    "disk-margins-nyquist": lambda t: mc.disk_margins(six(), of_ctrl(), sample_time=1e-3,
                                                      omega=[1.0, 4000.0]),
    "delay-margin-unstable": lambda t: mc.delay_margin(ct.tf([0.5], [1.0, -1.0])),
    "delay-margin-unstable-with-delay": lambda t: mc.delay_margin(six(), of_ctrl(),
                                                                  delay=0.5),
    "delay-margin-sampled-nyquist": lambda t: mc.delay_margin(
        ct.tf([0.9], [1.0, -0.5], 0.1), omega=[1.0, 40.0]),
    "delay-margin-loop-options": lambda t: mc.delay_margin(ct.tf([1.0], [1.0, 1.0]),
                                                           of_ctrl()),
    "spillover-force-limit": lambda t: mc.spillover(six(), ctrl6(), 0.0159, force_limit=1e5),
    "spillover-sample-time-long": lambda t: mc.spillover(six(), ctrl6(), 0.0159,
                                                          sample_time=1.0),
    # identified masses and the paper's examples
    "identify-K-not-symmetric": lambda t: mc.identify_masses([[1.0, 2.0], [0.0, 1.0]],
                                                             [1.0, 0.5]),
    "identify-K-indefinite": lambda t: mc.identify_masses(-np.eye(2), [1.0, 0.5]),
    "identify-periods-length": lambda t: mc.identify_masses(np.eye(2), [1.0]),
    "identify-periods-nonpositive": lambda t: mc.identify_masses(np.eye(2), [1.0, -1.0]),
    "identify-periods-equal": lambda t: mc.identify_masses(np.eye(2), [1.0, 1.0]),
    "identify-inconsistent": lambda t: mc.identify_masses(
        np.array([[2e8, -1e8], [-1e8, 1e8]]), [0.5, 0.499]),
    "ucla-masses": lambda t: mc.examples.ucla_math_science(masses=[1.0, 2.0]),
    # ground motions
    "motion-dt-zero": lambda t: mc.GroundMotion(0.0, np.zeros(10)),
    "motion-dt-negative": lambda t: mc.GroundMotion(-0.01, np.zeros(10)),
    "motion-dt-type": lambda t: mc.GroundMotion("0.01", np.zeros(10)),
    "motion-empty": lambda t: mc.GroundMotion(0.01, []),
    "motion-too-short": lambda t: mc.GroundMotion(0.01, [0.5]),
    "motion-not-finite": lambda t: mc.GroundMotion(0.01, [0.0, np.nan, 0.0]),
    "motion-not-1d": lambda t: mc.GroundMotion(0.01, np.zeros((2, 5))),
    "motion-complex": lambda t: mc.GroundMotion(0.01, np.zeros(5) + 1j),
    "noise-dt": lambda t: mc.band_limited_white_noise(0.0159, 10.0, 5.0, 0.0, seed=0),
    "noise-nyquist": lambda t: mc.band_limited_white_noise(0.0159, 60.0, 5.0, 0.01,
                                                           seed=0),
    "noise-S0": lambda t: mc.band_limited_white_noise(-1.0, 10.0, 5.0, 0.01, seed=0),
    "noise-band": lambda t: mc.band_limited_white_noise(0.0159, 10.0, 5.0, 0.01,
                                                        f_min=10.0, seed=0),
    "noise-dt-duration": lambda t: mc.band_limited_white_noise(0.0159, 1.0, 0.5, 1.0,
                                                               seed=0),
    "motion-dt-not-finite": lambda t: mc.GroundMotion(np.nan, np.zeros(10)),
    "motion-dt-tiny": lambda t: mc.GroundMotion(1e-320, np.zeros(10)),
    "noise-too-many-samples": lambda t: mc.band_limited_white_noise(0.0159, 10.0, 20.0,
                                                                    1e-9, seed=0),
    "noise-taper": lambda t: mc.band_limited_white_noise(0.0159, 10.0, 5.0, 0.01,
                                                         seed=0, taper=-1.0),
    "resample-dt-long": lambda t: gm().resampled(1.0),
    "resample-too-many-samples": lambda t: gm().resampled(1e-12),
    # record files
    "record-missing": lambda t: mc.read_record(t / "nothing.AT2"),
    "record-empty": lambda t: mc.read_record(text_file(t, "\n\n", "empty.AT2")),
    "record-too-short": lambda t: mc.read_record(text_file(t, "0.0 0.1\n"),
                                                 units="g"),
    "record-not-finite": lambda t: mc.read_record(peer(t, "0.1 NaN 0.3 0.4")),
    "record-fewer-than-header": lambda t: mc.read_record(peer(t, "0.1 0.2 0.3")),
    "record-more-than-header": lambda t: mc.read_record(peer(t, "0.1 0.2 0.3 0.4 0.5")),
    "record-bad-header": lambda t: mc.read_record(peer(t, "0.1", header="4 points")),
    "record-header-dt": lambda t: mc.read_record(
        peer(t, "0.1 0.2 0.3 0.4", header="NPTS=    4, DT=   0.0 SEC")),
    "record-dt-disagrees": lambda t: mc.read_record(peer(t, "0.1 0.2 0.3 0.4"),
                                                    dt=0.02),
    "record-dt-nonpositive": lambda t: mc.read_record(peer(t, "0.1 0.2 0.3 0.4"),
                                                      dt=0.0),
    "record-units-disagree": lambda t: mc.read_record(peer(t, "0.1 0.2 0.3 0.4"),
                                                      units="m/s2"),
    "record-units-missing": lambda t: mc.read_record(
        text_file(t, "0.0 0.1\n0.01 0.2\n")),
    "record-not-number": lambda t: mc.read_record(peer(t, "0.1 0.2 abc 0.4")),
    "record-time-not-uniform": lambda t: mc.read_record(
        text_file(t, "0.0 0.1\n0.01 0.2\n0.03 0.3\n"), units="g"),
    "record-not-text": lambda t: mc.read_record(text_file(t, "\x00\x01", "bin.AT2")),
    "record-line-not-text": lambda t: mc.read_record(peer_bytes(t, b"0.1\xb5 0.2 0.3 0.4")),
    "record-directory": lambda t: mc.read_record(t),
    "record-fifo": lambda t: mc.read_record(fifo(t, "pipe.AT2")),
    "record-too-large": lambda t: mc.read_record(sparse_file(t, "big.AT2", 2 ** 28 + 1)),
    "record-value-shape": lambda t: mc.read_record(peer(t, "0.1 0.2 0.3 0.")),
    "record-short-line": lambda t: mc.read_record(peer(t, "0.1 0.2\n0.3\n0.4")),
    "record-dt-not-finite": lambda t: mc.read_record(peer(t, "0.1 0.2 0.3 0.4"),
                                                     dt=np.inf),
    # simulation
    "simulate-motion": lambda t: mc.simulate(mc.closed_loop(six()), np.zeros(10)),
    "simulate-system": lambda t: mc.simulate("closed loop", gm()),
    "simulate-inputs": lambda t: mc.simulate(lqr_sys(["u[0]"]), gm()),
    "simulate-noise-sensors": lambda t: mc.simulate(
        ct.ss([[-1.0]], [[1.0, 1.0]], [[1.0]], 0, inputs=["ag", "noise[0]"]), gm()),
    "simulate-discrete": lambda t: mc.simulate(
        ct.ss(0.5, 1.0, 1.0, 0.0, dt=0.01, inputs=["ag"]), gm()),
    "compare-no-controller": lambda t: mc.compare(six(), [], gm()),
    "compare-floor": lambda t: mc.compare(six(), ctrl6(), gm(), floor=9),
    "compare-outputs": lambda t: mc.compare(six(), ctrl6(), gm(), outputs=("q",)),
    "higher-modes-none-left": lambda t: mc.higher_mode_response(
        six(), mc.imsc(six(), 6, [1.0, 1.0], 1.0), gm()),
    "higher-modes-required": lambda t: mc.higher_mode_response(six(), None, gm()),
    # frequency domain
    "frequency-systems-type": lambda t: mc.bode_comparison(3),
    "frequency-system-type": lambda t: mc.singular_values_comparison({"a": 3}),
    "frequency-omega": lambda t: mc.bode_comparison({"a": mc.closed_loop(six())},
                                                    omega=[-1.0, 1.0]),
    "frequency-output-name": lambda t: mc.select_channels(mc.closed_loop(six()),
                                                          ["q[0]"]),
    "pole-zero-output": lambda t: mc.pole_zero_comparison(
        {"a": mc.closed_loop(six())}, output=["z[0]", "z[1]"]),
    "pole-zero-prefix": lambda t: mc.pole_zero_comparison(
        {"a": mc.closed_loop(six())}, output="drift"),
    "damping-table-modal-size": lambda t: mc.modal_damping_table(
        mc.closed_loop(undamped3(), method="modal"), ctrl6()),
    "damping-table-poles": lambda t: mc.modal_damping_table(
        mc.closed_loop(mc.shear_building(1.0, 1.0, n=3,
                                         damping=mc.modal_damping(0.02))), ctrl6()),
    "h2-norm-type": lambda t: mc.h2_norm_checked(np.eye(2)),
    "h2-table-S0": lambda t: mc.h2_table({"a": mc.closed_loop(six())}, S0=-1.0),
    "h2-variance-type": lambda t: mc.h2_variance_check(np.eye(6), ctrl6(), 0.0159),
    "frequency-ax-type": lambda t: mc.pole_zero_comparison(
        {"a": mc.closed_loop(six())}, ax=3),
    "frequency-data-arguments": lambda t: mc.bode_comparison(
        mc.bode_comparison_response({"a": mc.closed_loop(six())}, omega=[1.0]),
        omega=[2.0]),
    "bode-response-channels": lambda t: mc.bode_comparison_response(
        {"a": mc.closed_loop(undamped3()), "b": mc.closed_loop(six())}, ["drift"]),
    "singular-values-response-omega": lambda t: mc.singular_values_comparison_response(
        {"a": mc.closed_loop(six())}, omega=[0.0, 1.0]),
    "pole-zero-response-prefix": lambda t: mc.pole_zero_comparison_response(
        {"a": mc.closed_loop(six())}, output="drift"),
    "frequency-ax-count": lambda t: mc.bode_comparison(
        {"a": mc.closed_loop(six())},
        ax=__import__("matplotlib.figure", fromlist=["Figure"]).Figure().subplots(2, 1)),
    # plots
    "plot-motion-units": lambda t: mc.plot_ground_motion(gm(), units="ft/s2"),
    "plot-results-type": lambda t: mc.plot_time_histories(3),
    "plot-signal-type": lambda t: mc.plot_time_histories(sim(), 3),
    "plot-signal-missing": lambda t: mc.plot_time_histories(sim(), "q[0]"),
    "plot-t-max": lambda t: mc.plot_time_histories(sim(), t_max=-1.0),
    "plot-higher-none-left": lambda t: mc.plot_higher_mode_contributions(
        six(), mc.imsc(six(), 6, [1.0, 1.0], 1.0), gm()),
    "higher-contributions-none-left": lambda t: mc.higher_mode_contributions_response(
        six(), mc.imsc(six(), 6, [1.0, 1.0], 1.0), gm()),
    "plot-higher-data-arguments": lambda t: mc.plot_higher_mode_contributions(
        mc.HigherModeContributionsResponse((1,), {}), modes=[2]),
    "plot-higher-required": lambda t: mc.plot_higher_mode_contributions(six(), ctrl6()),
    # tuning and study figures
    "tune-kind": lambda t: tune_args(kind="lqr"),
    "tune-budget": lambda t: tune_args(force_budget=-1),
    "tune-statistic": lambda t: tune_args(statistic="max"),
    "tune-quantile": lambda t: tune_args(quantile=1.5),
    "tune-rtol": lambda t: tune_args(rtol=1),
    "tune-bounds-type": lambda t: tune_args(bounds=1.0),
    "tune-bounds-order": lambda t: tune_args(bounds=(1, 0.1)),
    "tune-weights-tuned": lambda t: tune_args(weights={"R1": 1.0}),
    "tune-weights-key": lambda t: tune_args(weights={"Q": 1.0}),
    "tune-weights-type": lambda t: tune_args(weights=[1.0]),
    "tune-force-limit": lambda t: tune_args(options={"force_limit": 1e5}),
    "tune-max-evaluations": lambda t: tune_args(max_evaluations=1),
    "tune-budget-exceeded": lambda t: tune_args(force_budget=1, bounds=(1e-3, 1),
                                                motions=[noise_motion()]),
    "tune-budget-unused": lambda t: tune_args(force_budget=1e9, bounds=(1e-3, 1),
                                              motions=[noise_motion()]),
    "tune-budget-unreachable": lambda t: tune_args(force_budget=1e7, structure=sdof(),
                                                   motions=[sine_motion()]),
    "tune-run-failed": lambda t: tune_args(bounds=(0.1, 10.0), motions=[noise_motion()],
                                           options={"actuator": -1.0}),
    "warn-tune-not-monotone": lambda t: tune_args(
        kind="imsc", structure=sdof(), motions=[sine_motion()], force_budget=1.05e5,
        weights={"Q": [1e3, 0.0]}, bounds=(1e-4, 1.0)),
    "tradeoff-kind": lambda t: mc.tradeoff(six(), "lqr", [1.0], []),
    "tradeoff-kinds-empty": lambda t: mc.tradeoff(six(), [], [1.0], []),
    "tradeoff-kinds-repeated": lambda t: mc.tradeoff(six(), ["imsc", "imsc"], [1.0], []),
    "tradeoff-weights-type": lambda t: mc.tradeoff(six(), "imsc", [], []),
    "tradeoff-weight-positive": lambda t: mc.tradeoff(six(), "imsc", [1.0, -1.0], []),
    "tradeoff-weights-kind": lambda t: mc.tradeoff(six(), ["imsc", "mimsc"],
                                                   {"imsc": [1.0]}, []),
    "tradeoff-design-weights-kind": lambda t: mc.tradeoff(
        six(), "imsc", [1.0], [], design_weights={"mimsc": {}}),
    "tradeoff-quantile": lambda t: mc.tradeoff(six(), "imsc", [1.0], [], quantile=2),
    "instability-sweep-kind": lambda t: mc.instability_sweep(six(), {}, [], [0.1],
                                                             kind="damping"),
    "instability-sweep-covs-type": lambda t: mc.instability_sweep(six(), {}, [], 0.1),
    "instability-sweep-covs-empty": lambda t: mc.instability_sweep(six(), {}, [], []),
    "instability-sweep-covs-negative": lambda t: mc.instability_sweep(six(), {}, [],
                                                                      [-0.1]),
    "plot-study-frame": lambda t: mc.plot_force_cdf([1, 2]),
    "plot-study-column": lambda t: mc.plot_tradeoff(study_frame()),
    "plot-study-rows": lambda t: mc.plot_force_cdf(study_frame().iloc[:0]),
    "plot-study-design": lambda t: mc.plot_force_cdf(study_frame(), designs=["LQG"]),
    "plot-study-uncontrolled": lambda t: mc.plot_instability_rate(
        study_frame().iloc[:1].assign(cov=0.0)),
    "plot-study-metric": lambda t: mc.plot_reduction_cdf(study_frame(), "peak_force"),
    "plot-study-statistic": lambda t: mc.plot_force_cdf(study_frame(), statistic="max"),
    # more ground motions and records
    "kanai-tajimi-S0": lambda t: mc.kanai_tajimi(-1.0, 5.0, 0.01, seed=0),
    "kanai-tajimi-envelope": lambda t: mc.kanai_tajimi(1.0, 5.0, 0.01, seed=0,
                                                       envelope=(1.0,)),
    "kanai-tajimi-psd-omega": lambda t: mc.kanai_tajimi_psd([np.nan], 1.0, 15.6, 0.6),
    "near-fault-pga": lambda t: mc.near_fault_substitute(pga=-1.0),
    "near-fault-dt": lambda t: mc.near_fault_substitute(dt=16.0),
    "kanai-tajimi-taper": lambda t: mc.kanai_tajimi(1.0, 5.0, 0.01, seed=0, taper="yes"),
    "kanai-tajimi-dt": lambda t: mc.kanai_tajimi(1.0, 5.0, np.inf, seed=0),
    "write-record-motion": lambda t: mc.write_text_record(np.zeros(3), t / "r.txt"),
    # the paper's tables, design files and reports
    "table1-seeds": lambda t: mc.table1_statistics(0),
    "table2-record": lambda t: mc.table2(3),
    "table2-xi1": lambda t: mc.table2(gm(), xi1=[2.0]),
    "design-file-missing": lambda t: mc.load_design_file(t / "nothing.toml"),
    "design-file-type": lambda t: mc.load_design_file(3),
    "design-report-type": lambda t: mc.design_report(3, t / "out"),
    "reproduce-seeds": lambda t: mc.reproduce(t / "out", seeds=0, progress=False),
    # study files and the study's folder (test_study_file.py, test_cli_study.py)
    "study-file-missing": lambda t: mc.io.study_file.load_study_file(t / "nothing.toml"),
    "study-file-version": lambda t: mc.io.study_file.load_study_file(
        study_toml(t, ("format_version = 2\n", ""))),
    "study-file-design-weight": lambda t: mc.io.study_file.load_study_file(
        study_toml(t, ("R1 = 1.0", "R1 = -1"))),
    "study-file-design-method": lambda t: mc.io.study_file.load_study_file(
        study_toml(t, ("R1 = 1.0", "R1 = 1.0\nR = 2.0"))),
    "study-file-motions": lambda t: mc.io.study_file.load_study_file(
        study_toml(t, ("count = 2", "count = 2\nrecords = 'r'"))),
    "study-file-scheduler": lambda t: mc.io.study_file.load_study_file(
        study_toml(t, ("format_version = 2", "format_version = 2\nscheduler = 'cluster'"))),
    "study-file-sweep": lambda t: mc.io.study_file.load_study_file(study_toml(
        t, extra="[uncertainty]\nmass = [0.1, 0.2, 0.3]\nstiffness = [0.1, 0.2]\n")),
    "study-file-runs": lambda t: mc.io.study_file.load_study_file(study_toml(
        t, ("count = 2", "count = 10000"), "[uncertainty]\nstiffness = 0.1\nsamples = 10000\n")),
    "study-file-options": lambda t: mc.io.study_file.load_study_file(study_toml(
        t, extra='[options]\nsensors = ["a[1]"]\nsensor_noise = 0.0\n')),
    "study-report-foreign-file": lambda t: mc.paper.study_report.study_report(
        mc.io.study_file.load_study_file(study_toml(t)), one_row_study(),
        put(t / "out" / "study.csv", "mine").parent, progress=False),
    # report folders (the rules: test_output.py, test_report.py)
    "report-foreign-file": lambda t: mc.reproduce(
        put(t / "out" / "report.md", "mine").parent, seeds=1, progress=False),
    "report-path-is-folder": lambda t: mc.reproduce(
        put(t / "out" / "report.html", None).parent, seeds=1, progress=False,
        force=True),
    "report-out-not-folder": lambda t: mc.design_report(SIX_TOML, put(t / "out", "x")),
    "report-force-type": lambda t: mc.reproduce(t / "out", seeds=1, progress=False,
                                                force="yes"),
    "report-folder-locked": lambda t: mc.design_report(SIX_TOML, locked(t / "out")),
    "design-file-not-regular": lambda t: mc.load_design_file(
        (os.mkfifo(t / "fifo.toml"), t / "fifo.toml")[1]),
    "design-file-too-large": lambda t: mc.load_design_file(
        sparse_file(t, "big.toml", 129 * 2 ** 20)),
    "design-file-version": lambda t: mc.load_design_file(
        design_toml(t, version="format_version = 3\n")),
    "design-file-v1-indices": lambda t: mc.load_design_file(
        design_toml(t, version="")),
    "design-file-floors": lambda t: mc.load_design_file(
        design_toml(t, "masses = 1.0\nstiffnesses = 1.0\nfloors = 100000\n")),
    "design-file-evaluation-modes": lambda t: mc.load_design_file(
        design_toml(t, "masses = 1.0\nstiffnesses = 1.0\nfloors = 1200\n"
                       "[evaluation]\nmodes = 501\n")),
    "design-file-evaluation-controlled": lambda t: mc.load_design_file(
        (lambda p: (p.write_text(p.read_text().replace("modes = [0]", "modes = [600]")),
                    p)[1])(design_toml(t, "masses = 1.0\nstiffnesses = 1.0\nfloors = 1200\n"))),
    "design-file-stiffness-overflow": lambda t: mc.load_design_file(
        design_toml(t, "masses = 1.0\nstiffnesses = 1e308\nfloors = 3\n")),
    "design-file-matrix-not-regular": lambda t: mc.load_design_file(
        ((t / "zero.npy").symlink_to("/dev/zero"), k_file(t, "zero.npy"))[1]),
    "design-file-matrix-too-large": lambda t: mc.load_design_file(
        (sparse_file(t, "K.txt", 129 * 2 ** 20), k_file(t, "K.txt"))[1]),
    "design-file-matrix-complex": lambda t: mc.load_design_file(
        k_file(t, "K.npy", np.eye(3) * (1 + 1j))),
    "design-file-matrix-not-number": lambda t: mc.load_design_file(
        k_file(t, "K.csv", "1,2,SECRET\n")),
    # saved designs
    "save-controller-type": lambda t: mc.save_controller(six(), t / "d.npz"),
    "save-path-type": lambda t: mc.save_controller(ctrl6(), 42),
    "load-missing": lambda t: mc.load_controller(t / "nothing.npz"),
    "load-truncated": lambda t: mc.load_controller(truncated(t)),
    "load-not-npz": lambda t: mc.load_controller(text_file(t, "g1 = 0.25\n",
                                                           "design.npz")),
    "load-single-array": lambda t: mc.load_controller(
        (np.save(t / "a.npy", np.zeros(3)), t / "a.npy")[1]),
    "load-pickle": lambda t: mc.load_controller(
        (np.save(t / "o.npy", np.array([{}], dtype=object), allow_pickle=True),
         t / "o.npy")[1]),
    "load-not-design": lambda t: mc.load_controller(
        (np.savez(t / "x.npz", g1=np.zeros(1)), t / "x.npz")[1]),
    "load-format-version": lambda t: mc.load_controller(tampered(
        t, lambda a: set_version(a, "format_version", np.int64(4)))),
    "load-version-string": lambda t: mc.load_controller(tampered(
        t, lambda a: set_version(a, "modalctl_version", "banana"))),
    "load-missing-entry": lambda t: mc.load_controller(tampered(
        t, lambda a: a.pop("controller.g1"))),
    "load-checksum": lambda t: mc.load_controller(rewritten_without_checksum_update(t)),
    "load-wrong-shape": lambda t: mc.load_controller(tampered(
        t, lambda a: a.update({"controller.g1": np.zeros(2)}))),
    "load-not-finite": lambda t: mc.load_controller(tampered(
        t, lambda a: a.update({"controller.g2": np.array([np.nan])}))),
    "load-bad-meta": lambda t: mc.load_controller(tampered(
        t, lambda a: a.update({"meta": np.array("{not json")}))),
    "load-invalid-structure": lambda t: mc.load_controller(tampered(
        t, lambda a: a.update({"structure.M": a["structure.M"] + np.triu(
            np.ones((6, 6)), 1)}))),
    "load-corrupted": lambda t: mc.load_controller(corrupted(t)),
    "load-verify-fails": lambda t: mc.load_controller(tampered(
        t, lambda a: a.update({"controller.g1": a["controller.g1"] * 1.001})),
        verify=True),
    "load-verify-type": lambda t: mc.load_controller(saved(t), verify="yes"),
    "load-verify-modal": lambda t: mc.load_controller(tampered(
        t, lambda a: a.update({"structure.damping_ratios":
                               a["structure.damping_ratios"] * 1.5})), verify=True),
    "load-not-regular": lambda t: mc.load_controller(
        (os.mkfifo(t / "d.npz"), t / "d.npz")[1]),
    "load-directory": lambda t: mc.load_controller(
        ((t / "d.npz").mkdir(), t / "d.npz")[1]),
    "load-unexpected-entry": lambda t: mc.load_controller(
        with_member(t, "junk.npy", b"x")),
    "load-compressed-entry": lambda t: mc.load_controller(
        with_member(t, "controller.s.npy", bytes(10 ** 6), compress=True)),
    "load-forged-size": lambda t: mc.load_controller(forged_size(t)),
    "load-header-size": lambda t: mc.load_controller(forged_header(t)),
    "load-header-dtype": lambda t: mc.load_controller(tampered(
        t, lambda a: a.update({"controller.g1": a["controller.g1"].astype(np.float32)}))),
    "load-header-shape": lambda t: mc.load_controller(tampered(
        t, lambda a: a.update({"modal.Phi": np.zeros((6, 10000))}))),
    "load-meta-nested": lambda t: mc.load_controller(tampered(
        t, lambda a: a.update({"meta": np.array("[" * 10 ** 5 + "]" * 10 ** 5)}))),
    "load-meta-not-finite": lambda t: mc.load_controller(tampered(
        t, lambda a: a.update({"meta": np.array(str(a["meta"]).replace(
            '"riccati_residual": ', '"riccati_residual": NaN, "x": '))}))),
    "save-missing-folder": lambda t: mc.save_controller(ctrl6(), t / "no" / "d.npz"),
    "save-read-only": lambda t: mc.save_controller(
        ctrl6(), (saved(t).chmod(0o444), t / "design.npz")[1]),
    "save-directory": lambda t: mc.save_controller(
        ctrl6(), ((t / "d.npz").mkdir(), t / "d.npz")[1]),
    # saved estimators
    "save-estimator-controller": lambda t: mc.save_controller(
        mc.mimsc(six(), 1, 1e5, 1e5, 0.1), t / "d.npz", estimator=mc.kalman_filter(
            ctrl6(), mc.sensors(six(), ["a[5]"], 1e-5), S0=0.0159)),
    "save-estimator-type": lambda t: mc.save_controller(ctrl6(), t / "d.npz",
                                                        estimator="kalman"),
    "load-estimator-gain": lambda t: mc.load_estimator(tampered_kf(
        t, lambda a: a.update({"estimator.L": a["estimator.L"] * 1.001}))),
    "load-estimator-sensors": lambda t: mc.load_estimator(tampered_kf(
        t, lambda a: kf_meta(a, channels=["a[2]", "a[9]"]))),
    "load-estimator-rebuild": lambda t: mc.load_estimator(tampered_kf(
        t, lambda a: a.update({"sensors.noise": np.zeros(2)}))),
    "load-estimator-version": lambda t: mc.load_controller(tampered_kf(
        t, lambda a: set_version(a, "format_version", np.int64(1)))),
    "load-estimator-entry": lambda t: mc.load_controller(tampered_kf(
        t, lambda a: a.update({"estimator.F": np.zeros((2, 2))}))),
    "save-implementation-type": lambda t: mc.save_controller(
        ctrl6(), t / "design.npz", implementation=[("delay", 0.01)]),
    "save-implementation-key": lambda t: mc.save_controller(
        ctrl6(), t / "design.npz", implementation={"tau": 0.01}),
    "load-implementation-version": lambda t: mc.load_controller(tampered_impl(
        t, lambda a, m: a.update({"format_version": np.array(2, dtype=np.int64)}))),
    "load-implementation-entry": lambda t: mc.load_controller(tampered_impl(
        t, lambda a, m: m.pop("actuator"))),
    "load-implementation-meta": lambda t: mc.load_implementation(tampered_impl(
        t, lambda a, m: m.update({"gain": 1}))),
    "load-implementation-invalid": lambda t: mc.load_implementation(tampered_impl(
        t, lambda a, m: a.update({"implementation.actuator.A": np.array([[1.0]])}))),
    "load-estimator-meta": lambda t: mc.load_estimator(tampered_kf(
        t, lambda a: kf_meta(a, kind="particle filter"))),
    # design files with sensors and an estimator
    "design-file-sensor-channel": lambda t: mc.load_design_file(sensors_toml(
        t, '[sensors]\nchannels = ["a[0]", "a[3]"]\nnoise = 1e-5\n')),
    "design-file-sensor-noise": lambda t: mc.load_design_file(sensors_toml(
        t, '[sensors]\nchannels = ["a[0]", "a[2]"]\nnoise = [1e-5, 0.0]\n')),
    "design-file-modal-filter-accelerometer": lambda t: mc.load_design_file(sensors_toml(
        t, '[sensors]\nchannels = ["z[2]", "a[2]"]\nnoise = 0.0\n'
           '[estimator]\nkind = "modal-filter"\n')),
    "design-file-modal-filter-count": lambda t: mc.load_design_file(sensors_toml(
        t, '[sensors]\nchannels = ["z[2]"]\nnoise = 0.0\n'
           '[estimator]\nkind = "modal-filter"\n')),
    "design-file-sensors-v1": lambda t: mc.load_design_file((lambda p: (
        p.write_text(p.read_text().replace("format_version = 2\n", "")), p)[1])(
        sensors_toml(t, '[sensors]\nchannels = ["a[2]"]\nnoise = 1e-5\n'))),
    "design-file-estimator-without-sensors": lambda t: mc.load_design_file(sensors_toml(
        t, '[estimator]\nkind = "kalman"\n')),
    "design-file-implementation-value": lambda t: mc.load_design_file(sensors_toml(
        t, "[implementation]\nactuator_tau = 0.0\n")),
    "design-file-implementation-count": lambda t: mc.load_design_file(sensors_toml(
        t, "[implementation]\nforce_limit = [1e6, 1e6]\n")),
    "design-file-implementation-needs": lambda t: mc.load_design_file(sensors_toml(
        t, "[implementation]\npade_order = 3\n")),
    "design-file-implementation-size": lambda t: mc.load_design_file(sensors_toml(
        t, "[implementation]\ndelay = 0.01\n",
        "masses = 1.0\nstiffnesses = 1.0\nfloors = 501\n")),
    "design-file-implementation-loop": lambda t: (lambda d: mc.io.design_file.
        implementation_check(d, "MIMSC", d.design()["MIMSC"]))(mc.load_design_file(
            sensors_toml(t, "[implementation]\nsample_time = 5.0\n"))),
    "design-file-estimator-failed": lambda t: mc.load_design_file(node_toml(t)).estimators(),
    # warnings: a design is returned, and the problem is said
    "warn-uncontrolled-undamped": lambda t: mc.imsc(undamped3(), 1, [1.0, 1.0], 1.0),
    "warn-uncontrolled-rigid": lambda t: mc.mimsc(
        mc.Structure(np.eye(2), [[1.0, -1.0], [-1.0, 1.0]],
                     damping=mc.rayleigh_damping(a0=0.0, a1=0.01)), [1], 1.0, 1.0, 1.0),
    "warn-spillover": lambda t: mc.mimsc(mc.examples.six_story(actuators=[0, 5]), 1,
                                         1.0, 1.0, 0.1),
    "warn-spillover-imsc": lambda t: mc.imsc(
        mc.examples.six_story(actuators=mc.interstory_actuators(6, [0, 1, 2])), 3,
        [57.2, 1.0], 2.0),
    "warn-repeated-frequencies": lambda t: mc.modal_analysis(
        mc.Structure(np.eye(2), np.eye(2))),
    "warn-simulate-unstable": lambda t: mc.simulate(
        ct.ss([[0.1]], [[1.0]], [[1.0]], 0, inputs=["ag"]), gm()),
    "warn-closed-loop-unstable": lambda t: mc.closed_loop(
        mc.Structure(np.diag(np.full(6, 3.456e5)), mc.examples.six_story().K,
                     D=-np.eye(6)),
        mc.mimsc(mc.examples.six_story(), 1, 1e5, 1e5, 0.1)),
    "warn-damping-coupling": lambda t: mc.modal_analysis(
        mc.Structure(M3, K3, C=np.diag([1.0, 0.0, 0.0]))),
    "warn-implausible-pga": lambda t: mc.read_record(
        text_file(t, "0 0.0\n0.01 500.0\n", "a.txt"), units="m/s2"),
    "warn-ill-conditioned": lambda t: mc.modal_analysis(mc.Structure(
        np.eye(3), np.array([[1.001, -1.0, -1e-3], [-1.0, 2.0, -1.0],
                             [-1e-3, -1.0, 1.001]]) + 1e-15 * np.diag([1.0, 0, 0]))),
    "warn-overdamped-rayleigh": lambda t: mc.modal_analysis(mc.examples.six_story(
        damping=mc.rayleigh_damping(a0=0.05, a1=0.05))),
    "warn-overdamped-C": lambda t: mc.modal_analysis(mc.shear_building(
        1.0, 1.0, n=3, damping=10.0 * mc.shear_building(1.0, 1.0, n=3).K)),
    # suites, spectra and uncertainty
    "spectrum-period-negative": lambda t: mc.response_spectrum(gm(), [0.5, -1.0]),
    "spectrum-damping": lambda t: mc.response_spectrum(gm(), 1.0, damping=1.0),
    "spectrum-motion": lambda t: mc.response_spectrum(np.zeros(3), 1.0),
    "suite-corrupt-record": lambda t: mc.record_suite(
        put(t / "suite" / "bad.AT2", peer(t, "0.1 0.2 0.3 0.").read_text()).parent),
    "suite-no-records": lambda t: mc.record_suite(put(t / "suite" / "README.md", "x").parent),
    "suite-listed-link": lambda t: mc.record_suite([symlink(peer(t, "0.1 0.2 0.3 0.4"),
                                                            t / "link.AT2")]),
    "suite-listed-extension": lambda t: mc.record_suite([put(t / "README.md", "x")]),
    "suite-listed-text-units": lambda t: mc.record_suite([text_file(t, "0.1\n", "a.txt")]),
    "suite-scale-malformed": lambda t: mc.record_suite(peer(t, "0.1 0.2 0.3 0.4"),
                                                       scale=("rms", 1.0)),
    "suite-scale-target": lambda t: mc.record_suite(peer(t, "0.1 0.2 0.3 0.4"),
                                                    scale=("pga", -1)),
    "suite-scale-zero": lambda t: mc.record_suite(
        put(t / "zero.AT2", peer(t, "0.0 0.0 0.0 0.0").read_text()), scale=("pga", 1.0)),
    "suite-kind": lambda t: mc.synthetic_suite("pink", 1, seed=0, duration=1.0, dt=0.01),
    "suite-count": lambda t: mc.synthetic_suite("near_fault", 0, seed=0, duration=1.0,
                                                dt=0.01),
    "suite-seed": lambda t: mc.synthetic_suite("near_fault", 1, seed=-1, duration=1.0,
                                               dt=0.01),
    "suite-param-unknown": lambda t: mc.synthetic_suite("near_fault", 1, seed=0,
                                                        duration=1.0, dt=0.01, S0=1.0),
    "suite-param-missing": lambda t: mc.synthetic_suite("white_noise", 1, seed=0,
                                                        duration=1.0, dt=0.01),
    "suite-labels-unique": lambda t: mc.RecordSuite([gm(), gm()], labels=["a", "a"]),
    "warn-scale-factor": lambda t: mc.record_suite(
        put(t / "small.AT2", peer(t, "0.1 0.2 0.3 0.3").read_text()), scale=("pga", 50.0)),
    "uncertainty-cov": lambda t: mc.uncertainty(stiffness=-0.1),
    "uncertainty-samples": lambda t: mc.uncertainty(samples=0),
    "uncertainty-seed": lambda t: mc.uncertainty(seed=1.5),
    "uncertainty-sample-index": lambda t: mc.uncertainty(mass=0.1, samples=3).sample(
        undamped3(), 3),
    "uncertainty-structure": lambda t: mc.uncertainty(mass=0.1).factors(np.eye(2), 0),
    # studies
    "study-designs": lambda t: mc.study(six(), [], [gm()]),
    "study-design-value": lambda t: mc.study(six(), {"x": 1}, [gm()]),
    "study-uncontrolled-name": lambda t: mc.study(six(), {"uncontrolled": _mimsc6()},
                                                  [gm()]),
    "study-motions-empty": lambda t: mc.study(six(), {"x": None}, []),
    "study-motion-type": lambda t: mc.study(six(), {"x": None}, [np.zeros(3)]),
    "study-roof": lambda t: mc.study(six(), {"x": None}, [gm()], roof=9),
    "study-metrics": lambda t: mc.study(six(), {"x": None}, [gm()], metrics=["peak"]),
    "study-scheduler": lambda t: mc.study(six(), {"x": None}, [gm()], scheduler="gpu"),
    "study-batch-size": lambda t: mc.study(six(), {"x": None}, [gm()], batch_size=0),
    "study-noise-seed": lambda t: mc.study(six(), {"x": None}, [gm()], noise_seed=-1),
    "study-uncertainty": lambda t: mc.study(six(), {"x": None}, [gm()], uncertainty=3),
    "study-options-key": lambda t: mc.study(six(), {"x": None}, [gm()],
                                            options={"sensor": ["a[5]"]}),
    "study-options-noise": lambda t: mc.StudyOptions(sensors=["a[5]"]),
    "study-options-S0": lambda t: mc.StudyOptions(sensors=["a[5]"], sensor_noise=1e-5),
    "study-options-estimator": lambda t: mc.StudyOptions(estimator="lqe"),
    "study-publish-df": lambda t: mc.publish_study(3, t),
    "study-publish-foreign": lambda t: (text_file(t, "mine", "study.csv"),
                                        mc.publish_study(_frame(), t)),
    "batch-inputs": lambda t: mc.batch_time_response(
        mc.closed_loop(six()), np.arange(10) * 0.01, np.zeros((2, 2, 10))),
    "batch-finite": lambda t: mc.batch_time_response(
        mc.closed_loop(six()), np.arange(10) * 0.01, np.full((1, 1, 10), np.nan)),
}

# the tuning and study-figure rows
def tune_args(kind="mimsc", structure=None, motions=(), **kwargs):
    args = dict(force_budget=1e4) | kwargs
    return mc.tune(six() if structure is None else structure, kind,
                   motions=list(motions), **args)


def noise_motion():
    return mc.band_limited_white_noise(0.0159, 10.0, 1.0, 0.01, seed=0)


def sdof():
    """One story under a sine at twice its frequency (see tests/test_tuning.py)."""
    return mc.shear_building(1e5, 1e7, n=1, damping=mc.modal_damping(0.02))


def sine_motion():
    return mc.GroundMotion(0.01, np.sin(0.2 * np.arange(1001)))


def study_frame():
    import pandas as pd
    return pd.DataFrame({"design": ["uncontrolled", "IMSC"],
                         "spillover_index": [np.nan, 0.3], "stable": [True, True],
                         "peak_force": [0.0, 1e5], "reduction_peak_drift": [0.0, 0.3]})


# Public names that take no input that can be wrong, or are result
# containers built only by modalctl itself; every other public function or
# class must have at least one row.
NO_ROW_NEEDED = {
    "ActuatorGainWarning": "a warning class",
    "ModalEstimatorLoop": "result of closed_loop with an estimator (its methods have rows)",
    "ClosedLoop": "protocol; its implementations' methods have rows",
    "StateSpaceLoop": "result of closed_loop (a control.StateSpace)",
    "versions": "no arguments",
    "ModalModel": "result of modal_analysis",
    "ModalController": "result of imsc / mimsc (its save method has rows)",
    "SpilloverReport": "result of spillover",
    "SimulationResult": "result of simulate",
    "Comparison": "result of compare",
    "examples": "module; its functions have rows",
    "ModalDampingTable": "result of modal_damping_table",
    "H2Table": "result of h2_table",
    "H2VarianceCheck": "result of h2_variance_check",
    "BodeComparisonResponse": "result of bode_comparison_response",
    "SingularValuesComparisonResponse": "result of singular_values_comparison_response",
    "PoleZeroComparisonResponse": "result of pole_zero_comparison_response",
    "HigherModeContributionsResponse": "result of higher_mode_contributions_response",
    "Table1Statistics": "result of table1_statistics",
    "Table2Result": "result of table2",
    "DesignFile": "result of load_design_file",
    "Report": "result of reproduce / design_report",
    "ReportTable": "part of a Report",
    "KalmanFilter": "result of kalman_filter",
    "ModalFilter": "result of modal_filter",
    "DiskMargins": "result of disk_margins",
    "DelayMargin": "result of delay_margin",
    "ResponseSpectrum": "result of response_spectrum",
    "BatchResponse": "result of batch_time_response",
    "TuneResult": "result of tune",
}


def test_every_row_has_a_trigger_and_every_trigger_a_row():
    missing = sorted(set(ROWS) - set(TRIGGERS))
    extra = sorted(set(TRIGGERS) - set(ROWS))
    assert not missing, f"rows of docs/errors.md without a trigger: {missing}"
    assert not extra, f"triggers without a row in docs/errors.md: {extra}"


def test_every_public_function_has_a_row():
    covered = {row["function"].split(".")[0] for row in ROWS.values()}
    public = []
    for name in mc.__all__:
        obj = getattr(mc, name)
        if name.startswith("_") or name in NO_ROW_NEEDED:
            continue
        if inspect.isclass(obj) and issubclass(obj, (Warning, Exception)):
            continue
        if inspect.isfunction(obj) or inspect.isclass(obj):
            public.append(name)
    uncovered = sorted(set(public) - covered)
    assert not uncovered, (f"public names of modalctl.__all__ with no row in "
                           f"docs/errors.md: {uncovered}")


def test_every_documented_function_exists():
    for row in ROWS.values():
        obj = mc
        for part in row["function"].split("."):
            assert hasattr(obj, part), (f"docs/errors.md row {row['id']!r} names "
                                        f"{row['function']!r}, which does not exist")
            obj = getattr(obj, part)


@pytest.mark.parametrize("row_id", sorted(ROWS))
def test_documented_error(row_id, tmp_path):
    row = ROWS[row_id]
    expected = exception_type(row["type"])
    trigger = TRIGGERS.get(row_id)
    assert trigger is not None, f"no trigger for row {row_id!r}"
    if issubclass(expected, Warning):
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            trigger(tmp_path)
        messages = [str(w.message) for w in caught
                    if type(w.message) is expected]
        assert messages, (f"{row_id}: no {expected.__name__} issued; got "
                          f"{[(type(w.message).__name__, str(w.message)) for w in caught]}")
        assert any(re.search(row["pattern"], m) for m in messages), \
            f"{row_id}: {messages} do not match {row['pattern']!r}"
        return
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        with pytest.raises(Exception) as info:
            trigger(tmp_path)
    err = info.value
    assert type(err) is expected, (f"{row_id}: expected {expected.__name__}, got "
                                   f"{type(err).__name__}: {err}")
    # raised by modalctl's own checks, not from inside numpy or scipy
    origin = info.traceback[-1].frame.f_globals.get("__name__", "")
    assert not origin.startswith(("numpy", "scipy")), \
        f"{row_id}: {type(err).__name__} escaped from {origin}"
    assert re.search(row["pattern"], str(err)), \
        f"{row_id}: message {str(err)!r} does not match {row['pattern']!r}"


def test_a_design_error_is_a_value_error():
    assert issubclass(mc.DesignError, ValueError)
    assert issubclass(mc.SavedDesignError, ValueError)
    assert issubclass(mc.RecordFormatError, ValueError)
