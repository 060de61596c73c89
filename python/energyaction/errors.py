"""The package's error contract (README "Errors").

* Bad arguments: ``ValueError`` whose message starts with the argument's name.
* Bad or foreign files (corrupt, truncated, checksum mismatch, wrong format, non-finite data):
  :class:`FileFormatError`, a ``ValueError`` whose message names the file and what is wrong.
* I/O failures (missing file, read-only directory, disk full): ``OSError`` naming the path.

Every ``energyaction`` command prints these as one ``energyaction <command>: error: ...`` line and
exits with a non-zero status.
"""
from __future__ import annotations

__all__ = ["FileFormatError", "IntegrityWarning"]


class FileFormatError(ValueError):
    """A file that is not a valid energyaction file: corrupt, truncated, foreign, of a newer format,
    with a content hash that does not match, or with invalid (wrong dtype, non-finite) data. The
    message starts with the file name."""


class IntegrityWarning(UserWarning):
    """A file written by an earlier version without content hashes was read; its integrity could
    not be verified (it is used as it is)."""
