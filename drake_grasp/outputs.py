"""The files a run writes: checked before any work, and written atomically.

Every output (the plan JSON, the PNG figures, the HTML replay) goes through
:func:`atomic_write`: it is written to a temporary file in the same folder and renamed over
the target, so that a reader, a crash, a kill or a second run at the same time sees the old
file or the new one, never a half-written one.

:func:`check_outputs` runs before the work, so that a bad path fails at once: an output that
is a folder, a folder that cannot be written, two outputs on one file, an output that is an
input of the run (compared by device and inode, so a hard link or a symbolic link to an
input is caught whatever its name), and an existing file that drake-grasp did not write
(replaced only with ``force``; an input never).
"""

from __future__ import annotations

import contextlib
import json
import os
import tempfile
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path

from .errors import InputError

GENERATOR = "drake-grasp"
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
HTML_MARK = f'<meta name="generator" content="{GENERATOR}">'
HUMAN_FORMAT = "drake-grasp human model"  # the "format" of a fitted human model file
KINDS = ("plan", "png", "html", "human")


class OutputError(InputError):
    """An output path that cannot or must not be written."""


@dataclass(frozen=True)
class Output:
    """A file a run will write: its path, the option that named it, and its kind."""

    path: Path
    flag: str  # the command-line option or argument that named it, for messages
    kind: str  # "plan", "png", "html" or "human" (a fitted human model)


def atomic_write(path: str | os.PathLike, write: Callable[[Path], None]) -> Path:
    """Write a file by ``write(temporary_path)`` and rename it over ``path``.

    The temporary file lies in the target's folder (a rename within one file system is
    atomic), is flushed to disk before the rename, keeps an existing target's permissions,
    and is removed if ``write`` fails or the run is interrupted.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, name = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    os.close(fd)
    tmp = Path(name)
    try:
        write(tmp)
        with open(tmp, "rb+") as f:
            os.fsync(f.fileno())
        try:
            mode = path.stat().st_mode & 0o7777
        except OSError:
            mode = 0o666 & ~_umask()
        os.chmod(tmp, mode)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise
    return path


def write_text(path: str | os.PathLike, text: str) -> Path:
    """Write text (UTF-8) atomically."""
    return atomic_write(path, lambda tmp: tmp.write_text(text, encoding="utf-8"))


def _umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


# -- what is ours -------------------------------------------------------------------------------
def is_ours(path: Path, kind: str) -> bool:
    """Whether an existing file was written by drake-grasp, as a file of that kind."""
    try:
        if kind == "plan":
            with open(path, "rb") as f:
                data = json.loads(f.read(64 << 20))
            return isinstance(data, dict) and data.get("generator") == GENERATOR
        if kind == "human":
            with open(path, "rb") as f:
                data = json.loads(f.read(1 << 20))
            return isinstance(data, dict) and data.get("format") == HUMAN_FORMAT
        if kind == "png":
            return png_software(path) == GENERATOR
        if kind == "html":
            with open(path, "rb") as f:
                return HTML_MARK.encode() in f.read(8192)
    except (OSError, ValueError):
        return False
    raise ValueError(f"unknown output kind {kind!r}")


def png_software(path: Path) -> str | None:
    """The ``Software`` text of a PNG (None if it is not a PNG or has none)."""
    import struct

    with open(path, "rb") as f:
        if f.read(8) != PNG_SIGNATURE:
            return None
        while True:
            head = f.read(8)
            if len(head) < 8:
                return None
            length, kind = struct.unpack(">I4s", head)
            if kind in (b"IDAT", b"IEND") or length > 1 << 20:
                return None  # text chunks we write come before the image data
            body = f.read(length)
            f.read(4)  # CRC
            if kind == b"tEXt" and b"\0" in body:
                key, value = body.split(b"\0", 1)
                if key == b"Software":
                    return value.decode("latin-1")


# -- checks before the work -------------------------------------------------------------------
def check_outputs(outputs: Iterable[Output], inputs: Iterable, *, force: bool = False) -> None:
    """Raise OutputError for an output that must not or cannot be written (see the module).

    ``inputs`` are the files the run reads; missing ones are skipped.
    """
    outputs = list(outputs)
    ids = {}
    for f in inputs:
        key = _file_id(f)
        if key is not None:
            ids.setdefault(key, Path(f))
    prior = []
    for out in outputs:
        p = out.path
        if out.kind not in KINDS:
            raise ValueError(f"unknown output kind {out.kind!r}")
        if p.name in ("", ".", "..") or p.is_dir():
            raise OutputError(f"{out.flag} {p} is a folder; give a file name")
        key = _file_id(p)
        if key is not None and key in ids:
            raise OutputError(
                f"{out.flag} {p} is an input of this run ({ids[key]}); choose another path"
                + (" (--force never replaces an input)" if force else "")
            )
        if out.kind == "png" and p.suffix.lower() != ".png":
            raise OutputError(f"{out.flag} {p} must end in .png")
        if out.kind == "human" and p.suffix.lower() != ".json":
            raise OutputError(f"{out.flag} {p} must end in .json (models are read by their suffix)")
        for other in prior:
            if _same_file(p, other.path):
                raise OutputError(f"{out.flag} {p} and {other.flag} {other.path} are the same file")
        prior.append(out)
        if p.exists() and not p.is_file():
            raise OutputError(f"{out.flag} {p} exists and is not a regular file")
        if p.exists() and not force and not is_ours(p, out.kind):
            what = {"plan": "a drake-grasp plan", "png": "a drake-grasp figure", "html": "a drake-grasp page",
                    "human": "a drake-grasp human model"}  # fmt: skip
            raise OutputError(f"{out.flag} {p} exists and is not {what[out.kind]}; use --force to replace it")
        _check_writable(out)


def _check_writable(out: Output) -> None:
    """The output's folder exists (or can be made) and a file can be created in it."""
    folder = out.path.parent
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(f"{out.flag} {out.path}: cannot make the folder {folder}: {exc.strerror}") from None
    try:
        fd, name = tempfile.mkstemp(prefix=f".{out.path.name}.", suffix=".tmp", dir=folder)
    except OSError as exc:
        raise OutputError(f"{out.flag} {out.path}: cannot write in {folder}: {exc.strerror}") from None
    os.close(fd)
    os.unlink(name)


def _same_file(a: Path, b: Path) -> bool:
    if os.path.realpath(a) == os.path.realpath(b):
        return True
    key = _file_id(a)
    return key is not None and key == _file_id(b)


def _file_id(path) -> tuple | None:
    """(device, inode) of an existing file, following symbolic links; None if missing."""
    try:
        st = os.stat(path)
    except (OSError, TypeError, ValueError):
        return None
    return (st.st_dev, st.st_ino)
