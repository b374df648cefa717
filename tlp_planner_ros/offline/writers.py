"""
Trajectory files written chunk by chunk: memory bounded by a chunk, not by the motion.

:func:`open_writer` returns a writer for ``.csv`` (t, q, qd, qdd per joint) or ``.npz``
(t, q, qd, qdd, qddd, s, joint_names), whose :meth:`TrajectoryWriter.write` appends one
:class:`~.core.timing.trajectory.SampledTrajectory` after another. CSV rows are written
as they come. An NPZ archive holds ``.npy`` members whose length is known only at the end:
each array grows in a temporary ``.npy`` file whose header is rewritten with the final
shape (:mod:`numpy.lib.format`, header padded to a fixed size), and on close the members
are copied into the archive in blocks. A writer that is not closed cleanly leaves no file.
"""

from __future__ import annotations

import os
from pathlib import Path as FilePath
import shutil
import tempfile
from typing import BinaryIO, Optional, Sequence, TextIO
import zipfile

import numpy as np

from ..core.timing.trajectory import SampledTrajectory

#: NPZ members: the trajectory's arrays (name, attribute, per joint).
NPZ_ARRAYS = (('t', False), ('q', True), ('qd', True), ('qdd', True), ('qddd', True),
              ('s', False))

# room for any shape (rows up to 1e15, columns up to 1e6) in the .npy header
_HEADER_SHAPE = (10 ** 15, 10 ** 6)


class TrajectoryWriter:
    """Append sampled trajectories to a file; close to finish it (a context manager)."""

    def __init__(self, path: str, joint_names: Sequence[str]) -> None:
        """Write to ``path``, the joints named ``joint_names``."""
        self.path = FilePath(path)
        self.joint_names = list(joint_names)
        self.samples = 0

    def write(self, trajectory: SampledTrajectory) -> None:
        """Append the samples of ``trajectory``."""
        if trajectory.dof != len(self.joint_names):
            raise ValueError(f'trajectory: expected {len(self.joint_names)} joints, got '
                             f'{trajectory.dof}')
        self._write(trajectory)
        self.samples += len(trajectory)

    def close(self) -> None:
        """Finish the file."""

    def discard(self) -> None:
        """Give up: remove what was written."""

    def _write(self, trajectory: SampledTrajectory) -> None:
        raise NotImplementedError

    def __enter__(self) -> 'TrajectoryWriter':
        """Return the writer."""
        return self

    def __exit__(self, kind, value, traceback) -> None:
        """Close the file, or discard it when the block raised."""
        if kind is None:
            self.close()
        else:
            self.discard()


class CsvWriter(TrajectoryWriter):
    """CSV: a header line, then one row per sample (t, q_j, qd_j, qdd_j)."""

    def __init__(self, path: str, joint_names: Sequence[str]) -> None:
        """Open ``path`` and write the header."""
        super().__init__(path, joint_names)
        self._file: Optional[TextIO] = open(self.path, 'w')
        header = ['t'] + [f'{kind}_{name}' for kind in ('q', 'qd', 'qdd')
                          for name in self.joint_names]
        self._file.write(','.join(header) + '\n')

    def _write(self, trajectory: SampledTrajectory) -> None:
        table = np.column_stack([trajectory.t, trajectory.q, trajectory.qd, trajectory.qdd])
        np.savetxt(self._file, table, delimiter=',', fmt='%.10g')

    def close(self) -> None:
        """Close the file."""
        if self._file is not None:
            self._file.close()
            self._file = None

    def discard(self) -> None:
        """Close and remove the file."""
        self.close()
        self.path.unlink(missing_ok=True)


class NpzWriter(TrajectoryWriter):
    """NPZ: one growing ``.npy`` per array in a temporary folder, zipped on close."""

    def __init__(self, path: str, joint_names: Sequence[str]) -> None:
        """Make the temporary folder next to ``path`` (same file system)."""
        super().__init__(path, joint_names)
        self._folder = tempfile.mkdtemp(prefix='.tlp-npz-', dir=self.path.parent or '.')
        self._files: dict[str, BinaryIO] = {}
        self._offsets: dict[str, int] = {}

    def _write(self, trajectory: SampledTrajectory) -> None:
        for name, per_joint in NPZ_ARRAYS:
            values = np.ascontiguousarray(getattr(trajectory, name), dtype='<f8')
            if name not in self._files:
                handle = open(os.path.join(self._folder, f'{name}.npy'), 'w+b')
                self._offsets[name] = _write_header(handle, _HEADER_SHAPE[:1 + per_joint])
                self._files[name] = handle
            self._files[name].write(values.tobytes())

    def close(self) -> None:
        """Rewrite the headers with the final shapes and zip the members into ``path``."""
        dof = len(self.joint_names)
        members = []
        for name, per_joint in NPZ_ARRAYS:
            member = os.path.join(self._folder, f'{name}.npy')
            handle = self._files.pop(name, None) or open(member, 'w+b')
            shape = (self.samples, dof) if per_joint else (self.samples,)
            size = self._offsets.get(name)
            if size is None:  # nothing written: an empty array
                _write_header(handle, shape)
            else:
                handle.seek(0)
                _write_header(handle, shape, size)
            handle.close()
            members.append((f'{name}.npy', member))
        names = os.path.join(self._folder, 'joint_names.npy')
        np.save(names, np.array(self.joint_names))
        members.append(('joint_names.npy', names))
        partial = self.path.with_name(self.path.name + '.partial')
        with zipfile.ZipFile(partial, 'w', zipfile.ZIP_STORED, allowZip64=True) as archive:
            for arcname, member in members:
                with open(member, 'rb') as source, archive.open(arcname, 'w',
                                                                force_zip64=True) as target:
                    shutil.copyfileobj(source, target, 1 << 20)
        os.replace(partial, self.path)
        shutil.rmtree(self._folder, ignore_errors=True)

    def discard(self) -> None:
        """Remove the temporary members; no archive is written."""
        for handle in self._files.values():
            handle.close()
        self._files.clear()
        shutil.rmtree(self._folder, ignore_errors=True)


def _write_header(handle: BinaryIO, shape: tuple, size: Optional[int] = None) -> int:
    """Write a version 1.0 ``.npy`` header for float64 ``shape``, padded to ``size`` bytes."""
    header = {'descr': '<f8', 'fortran_order': False, 'shape': shape}
    text = repr(header).encode('latin1')
    # magic (6) + version (2) + length (2) + text + padding + newline, a multiple of 64
    if size is None:
        size = -(-(10 + len(text) + 1) // 64) * 64
    padding = size - 10 - len(text) - 1
    if padding < 0:
        raise ValueError(f'npy header: {shape} does not fit in {size} bytes')
    handle.write(np.lib.format.magic(1, 0))
    handle.write((size - 10).to_bytes(2, 'little'))
    handle.write(text + b' ' * padding + b'\n')
    return size


def open_writer(path: str, joint_names: Sequence[str]) -> TrajectoryWriter:
    """Return the writer for ``path`` by its suffix: ``.csv``, else NPZ."""
    if str(path).endswith('.csv'):
        return CsvWriter(path, joint_names)
    return NpzWriter(path, joint_names)
