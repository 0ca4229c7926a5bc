"""Typed errors. Each carries the file or value at fault, so the CLI can print one clear line."""

from __future__ import annotations

from pathlib import Path


class DaaError(Exception):
    """Base of every error the CLI reports as one line instead of a traceback."""


class ConfigError(DaaError, ValueError):
    """A configuration value that is missing, unknown or out of range."""


class UnknownNameError(ConfigError):
    """A name (task, variation, object set, preset, ...) that is not one of the valid ones."""

    def __init__(self, kind: str, name: str, valid: list[str] | tuple[str, ...]):
        self.kind, self.name, self.valid = kind, name, list(valid)
        super().__init__(f"unknown {kind} {name!r}; valid: {', '.join(sorted(self.valid))}")


class DatasetError(DaaError):
    """A dataset that cannot be read or written as asked. `path` names the file at fault."""

    def __init__(self, path: str | Path | None, message: str):
        self.path = None if path is None else Path(path)
        self.message = message
        super().__init__(f"{self.path}: {message}" if self.path is not None else message)


class MissingFileError(DatasetError, FileNotFoundError):
    """A file the dataset layout requires is absent."""


class CodebaseVersionError(DatasetError):
    """`meta/info.json` names a codebase version this reader does not support."""


class SchemaError(DatasetError):
    """A feature with the wrong shape or dtype, or a missing key."""


class CorruptFileError(DatasetError):
    """A parquet, JSON or video file that cannot be decoded."""


class ChecksumError(CorruptFileError):
    """A data or video file whose bytes differ from the SHA-256 recorded when it was written
    (`daa dataset validate --deep`): damaged on disk or in a copy."""


class TimestampError(DatasetError):
    """Timestamps that drift from the dataset's fps beyond the tolerance."""


class UnsafePathError(DatasetError):
    """A path from the dataset's metadata that leads out of the dataset folder (a `../` or
    absolute template, a symlink) or to something other than a regular file."""


class DatasetIndexError(DatasetError, IndexError):
    """A frame or episode index outside the dataset."""


class WriterLockedError(DatasetError):
    """Another writer holds the dataset's lock."""


class CheckpointError(DaaError):
    """A checkpoint that is missing, incomplete or does not match the model."""


class TrainingError(DaaError):
    """Training cannot go on (non-finite loss, a dataset that cannot serve the config, ...)."""


class SimError(DaaError):
    """The simulator was asked for something it cannot do."""


class RenderError(SimError):
    """The renderer could not start (no OpenGL context): no episode can run, so an
    evaluation stops instead of recording every episode as a failure."""
