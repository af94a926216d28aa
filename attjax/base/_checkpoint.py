"""Resumable job directories: atomic ``.npz`` writes and a manifest that pins the parameters.

Layout of a directory::

    manifest.json      format, parameters (scalars, and a SHA-256 of every input array), chunking
    inputs.npz         the input arrays themselves
    chunks/00012.npz   the results of chunk 12, written atomically (temp file, fsync, rename)
    <result>.npz       the assembled result, written last (atomically too)

A chunk file exists only once complete, so a run killed at any moment (even ``kill -9``
mid-write) leaves complete chunks and at most a stale temp file, which the next run
removes. Opening a directory made with other parameters raises, naming each difference.
"""

import hashlib
import json
import os
import pathlib

import numpy as np

FORMAT_VERSION = 1
MANIFEST = "manifest.json"
INPUTS = "inputs.npz"
CHUNKS = "chunks"
TEMP_MARK = ".tmp-"


def atomic_write(path, write):
    """Write ``path`` through ``write(file)`` atomically: readers see the old file or the whole
    new one (a temporary file, synced, renamed over it)."""
    path = pathlib.Path(path)
    tmp = path.with_name(f".{path.name}{TEMP_MARK}{os.getpid()}")
    try:
        with open(tmp, "wb") as f:
            write(f)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
    try:  # make the rename itself durable
        fd = os.open(path.parent, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)
    except OSError:  # directories cannot be opened on every platform
        pass


def atomic_savez(path, **arrays):
    """``np.savez`` to ``path`` atomically: readers see the old file or the whole new one."""
    atomic_write(path, lambda f: np.savez(f, **arrays))


def atomic_write_text(path, text):
    atomic_write(path, lambda f: f.write(text.encode()))


def fingerprint(array):
    """``{"shape", "dtype", "sha256"}`` of an array's exact contents."""
    array = np.ascontiguousarray(array)
    digest = hashlib.sha256(f"{array.dtype.str}{array.shape}".encode() + array.tobytes()).hexdigest()
    return {"shape": list(array.shape), "dtype": array.dtype.str, "sha256": digest}


def _differences(saved, now):
    lines = []
    for key in sorted(set(saved) | set(now)):
        a, b = saved.get(key), now.get(key)
        if a == b:
            continue
        if isinstance(a, dict) and isinstance(b, dict) and "sha256" in a:
            detail = "different values" if a["shape"] == b["shape"] else f"shape {a['shape']} vs {b['shape']}"
            lines.append(f"{key}: {detail}")
        else:
            lines.append(f"{key}: {a!r} (saved) vs {b!r} (now)")
    return lines


class Checkpoint:
    """A job directory for ``n_chunks`` chunks of a job defined by ``scalars`` and ``arrays``.

    ``chunk_size`` of an existing directory wins: ``None`` adopts it, a different number
    raises; a new directory takes ``chunk_size`` or, when ``None``, ``default_chunk_size()``.
    ``kind`` names the job (``"attjax.sweep"``) and guards against mixing jobs.
    """

    def __init__(
        self,
        directory,
        *,
        kind,
        scalars,
        arrays,
        chunk_size,
        default_chunk_size,
        n_items,
        fields,
        writer=True,
    ):
        self.directory = pathlib.Path(directory)
        self.writer = writer
        parameters = {**scalars, **{k: fingerprint(v) for k, v in arrays.items()}}
        manifest_path = self.directory / MANIFEST
        if manifest_path.exists():
            manifest = json.loads(manifest_path.read_text())
            if manifest.get("format") != kind:
                raise ValueError(
                    f"{self.directory} holds a {manifest.get('format')!r} job, not {kind!r}; "
                    "choose another output directory"
                )
            differences = _differences(manifest["parameters"], json.loads(json.dumps(parameters)))
            if differences:
                raise ValueError(
                    f"{self.directory} holds a job made with different parameters; refusing to "
                    "resume into it (use another output directory, or delete this one to start "
                    "over):\n  " + "\n  ".join(differences)
                )
            if chunk_size is not None and chunk_size != manifest["chunk_size"]:
                raise ValueError(
                    f"{self.directory} was written with chunk_size={manifest['chunk_size']}; "
                    f"resume with that chunk size (or None), not {chunk_size}"
                )
            self.chunk_size = manifest["chunk_size"]
        else:
            self.chunk_size = chunk_size = chunk_size if chunk_size is not None else default_chunk_size()
            if writer:
                (self.directory / CHUNKS).mkdir(parents=True, exist_ok=True)
                atomic_savez(self.directory / INPUTS, **arrays)
                manifest = {
                    "format": kind,
                    "format_version": FORMAT_VERSION,
                    "parameters": parameters,
                    "chunk_size": chunk_size,
                    "n_items": n_items,
                    "fields": fields,
                }
                atomic_write_text(manifest_path, json.dumps(manifest, indent=1) + "\n")
        if writer:
            for stale in (self.directory / CHUNKS).glob(f".*{TEMP_MARK}*"):
                stale.unlink(missing_ok=True)

    def _chunk_path(self, index):
        return self.directory / CHUNKS / f"{index:05d}.npz"

    def load(self, index, names, length):
        """The arrays of a finished chunk, or ``None`` when it is missing or unreadable."""
        path = self._chunk_path(index)
        if not path.exists():
            return None
        try:
            with np.load(path) as data:
                values = {name: data[name] for name in names}
        except Exception:  # not a complete npz: recompute it (atomic writes make this rare)
            return None
        if any(v.shape != (length,) for v in values.values()):
            return None
        return values

    def save(self, index, values):
        if self.writer:
            atomic_savez(self._chunk_path(index), **values)
