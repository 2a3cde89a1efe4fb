"""Publishing a study's DataFrame into an output folder (``study.parquet``, ``study.csv``).

`modalctl.study` (analysis layer) writes its checkpoint parts itself, with
the base layer's atomic writes only: the analysis layer may not import
``io``. The final files go through `io.output.OutputDir` here, under the
report-folder rules (lock, manifest, never overwriting a file modalctl did
not write); the command line publishes a study's report in the same commit.
"""

from __future__ import annotations

import io
from pathlib import Path
from typing import Any, Mapping

from .output import OutputDir

__all__ = ["publish_study", "study_files", "STUDY_FILES"]

#: The files `publish_study` writes, relative to the output folder.
STUDY_FILES = ("study.parquet", "study.csv")


def study_files(df: Any) -> dict[str, bytes]:
    """``{"study.parquet": bytes, "study.csv": bytes}`` of a study's DataFrame.

    What `publish_study` writes, for a caller that commits them itself with
    other files (the ``modalctl study`` report, whose folder it holds
    locked for the whole run). The Parquet bytes keep ``df.attrs``.

    Raises
    ------
    TypeError
        If `df` is not a pandas DataFrame.
    """
    import pandas as pd
    if not isinstance(df, pd.DataFrame):
        raise TypeError(f"df must be a pandas.DataFrame (from modalctl.study), got "
                        f"{type(df).__name__}")
    buf = io.BytesIO()
    df.to_parquet(buf, index=False)
    return {"study.parquet": buf.getvalue(),
            "study.csv": df.to_csv(index=False).encode("utf-8")}


def publish_study(df: Any, out, *, force: bool = False,
                  files: Mapping[str, bytes] | None = None) -> list[Path]:
    """Write a study's DataFrame as ``out/study.parquet`` and ``out/study.csv``.

    Both files (and `files`, e.g. a report) are committed atomically into
    `out` under the report-folder rules of `modalctl.io.output`: the lock
    ``.modalctl.lock``, the manifest, and a file modalctl did not write is
    never overwritten (unless `force`). The Parquet file keeps
    ``df.attrs`` (configuration snapshot, fingerprint, version) in its
    metadata; the study's checkpoint folder ``.modalctl-study-<fingerprint>``
    is left as it is.

    Parameters
    ----------
    df : pandas.DataFrame
        What `study` returned.
    out : str or path-like
        The output folder (created if missing).
    force : bool, optional
        Overwrite foreign files at these paths (default False).
    files : mapping of str to bytes, optional
        More files to publish in the same commit (relative paths).

    Returns
    -------
    list of Path
        The files written.

    Raises
    ------
    TypeError
        If `df` is not a pandas DataFrame.
    OutputConflictError
        If a file modalctl did not write sits at one of the paths.
    OutputLockedError
        If another run holds the folder's lock.

    See Also
    --------
    study : makes the DataFrame (and its checkpoints in the same folder).

    Examples
    --------
    >>> import modalctl, pandas as pd, tempfile
    >>> df = pd.DataFrame({"design": ["MIMSC"], "peak_drift": [0.01]})
    >>> with tempfile.TemporaryDirectory() as folder:
    ...     [p.name for p in modalctl.publish_study(df, folder)]
    ['study.parquet', 'study.csv']
    """
    payload = study_files(df)
    payload.update(files or {})
    with OutputDir(out, force=force, reserved=tuple(payload),
                   generator="modalctl study") as folder:
        return folder.commit(payload)
