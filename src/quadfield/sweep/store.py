"""A sweep's results folder: one row per run, chunk by chunk, every file written atomically.

Layout of ``--out DIR``::

    sweep.json            the sweep as loaded (everything that decides its runs) and its digest
    sweep.toml            the sweep file's own text, for people
    chunks/runs-NNNNNN.parquet         the rows of chunk NNNNNN (one per run of it)
    chunks/paths-NNNNNN.parquet        their trajectories, when the sweep keeps them
    results.parquet, results.csv       every finished chunk's rows, in run order
    paths.parquet                      every finished chunk's trajectories, when kept
    status.json           runs and chunks done, whether the sweep is complete, throughput

A chunk's file appears whole or not at all (written beside, then renamed), so a sweep killed
at any instant keeps every chunk it finished; ``--resume`` flies exactly the chunks whose file
is missing. The folder is locked (``flock``) while a sweep writes it: a second sweep on the
same folder is refused with one line.
"""

from __future__ import annotations

import dataclasses
import fcntl
import json
import os
import re
from pathlib import Path
from typing import Any

from quadfield.errors import InputError
from quadfield.sim.result import atomic_write
from quadfield.sweep.spec import Draw, Sweep

CHUNKS = "chunks"
RESULTS_PARQUET = "results.parquet"
RESULTS_CSV = "results.csv"
PATHS_PARQUET = "paths.parquet"
SWEEP_JSON = "sweep.json"
SWEEP_TOML = "sweep.toml"
STATUS_JSON = "status.json"
_CHUNK = re.compile(r"^runs-(\d{6,})\.parquet$")


def chunk_path(folder: Path, index: int, kind: str = "runs") -> Path:
    """The file of chunk ``index`` (``kind`` "runs" or "paths")."""
    return folder / CHUNKS / f"{kind}-{index:06d}.parquet"


def _synced(write: Any) -> Any:
    """``write(file)`` followed by flushing the file to the disk (a kept chunk survives a
    power cut, not only a kill)."""

    def write_and_sync(file: Any) -> None:
        write(file)
        file.flush()
        os.fsync(file.fileno())

    return write_and_sync


def atomic_write_bytes(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` whole or not at all (``sim.result.atomic_write``, synced)."""
    atomic_write(path, _synced(lambda file: file.write(data)), binary=True)


def write_table(path: Path, table: Any, fmt: str = "parquet") -> None:
    """Write the pyarrow ``table`` to ``path`` atomically as Parquet or CSV."""
    import pyarrow.csv as pacsv
    import pyarrow.parquet as pq

    def write(file: Any) -> None:
        if fmt == "parquet":
            pq.write_table(table, file, compression="zstd")
        else:
            pacsv.write_csv(table, file)

    atomic_write(path, _synced(write), binary=True)


def sweep_to_json(sweep: Sweep) -> str:
    """``sweep`` as JSON text (``sweep_from_json`` reads it back)."""
    data = dataclasses.asdict(sweep)
    return json.dumps(data, indent=1, sort_keys=True)


def sweep_from_json(text: str, where: str) -> Sweep:
    """The ``Sweep`` that ``sweep_to_json`` wrote; InputError naming ``where`` otherwise."""
    try:
        data = json.loads(text)
        data["fixed"] = tuple((k, v) for k, v in data["fixed"])
        data["grid"] = tuple((k, tuple(v)) for k, v in data["grid"])
        data["draws"] = tuple(Draw(d["key"], d["kind"], tuple(d["args"])) for d in data["draws"])
        data["world_params"] = tuple((k, v) for k, v in data["world_params"])
        return Sweep(**data)
    except (ValueError, KeyError, TypeError) as exc:
        raise InputError(where, None, f"not a sweep record ({exc})") from None


class SweepFolder:
    """The results folder of one sweep, locked while it is written (a context manager)."""

    def __init__(
        self, out: str | Path, sweep: Sweep, *, resume: bool, source_text: str = ""
    ) -> None:
        """``out`` the folder; ``resume`` continue the sweep it holds (the same sweep);
        ``source_text`` the sweep file's text (kept as sweep.toml)."""
        self.path = Path(out)
        self.sweep = sweep
        self.resume = resume
        self.source_text = source_text
        self._fd: int | None = None

    def __enter__(self) -> SweepFolder:
        path, where = self.path, "--out"
        if path.exists() and not path.is_dir():
            raise InputError(where, None, f"'{path}' is not a folder")
        try:
            (path / CHUNKS).mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise InputError(where, None, f"cannot create '{path}': {exc.strerror}") from None
        self._fd = os.open(path, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0))
        try:
            fcntl.flock(self._fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            os.close(self._fd)
            self._fd = None
            raise InputError(where, None, f"'{path}' is being written by another sweep") from None
        try:
            self._check_record()
        except BaseException:
            self.__exit__()
            raise
        return self

    def __exit__(self, *exc: Any) -> None:
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None

    def _check_record(self) -> None:
        record = self.path / SWEEP_JSON
        where = "--out"
        if record.exists():
            held = sweep_from_json(record.read_text(), str(record))
            if not self.resume:
                raise InputError(
                    where,
                    None,
                    f"'{self.path}' already holds sweep '{held.name}': add --resume to continue "
                    "it, or choose another folder",
                )
            if held.digest != self.sweep.digest:
                raise InputError(
                    where,
                    None,
                    f"'{self.path}' holds another sweep ('{held.name}', or this one changed since): "
                    "--resume continues only the very sweep it started; choose another folder",
                )
            return
        stray = [p.name for p in self.path.iterdir() if p.name != CHUNKS]
        stray += [p.name for p in (self.path / CHUNKS).iterdir()]
        if stray:
            raise InputError(
                where, None, f"'{self.path}' is not empty and holds no sweep: choose another folder"
            )
        if self.resume:
            pass  # nothing to resume: a fresh start
        atomic_write_bytes(self.path / SWEEP_TOML, self.source_text.encode())
        atomic_write_bytes(record, sweep_to_json(self.sweep).encode())

    def done_chunks(self) -> set[int]:
        """The chunks whose rows are on disk."""
        done = set()
        for entry in os.scandir(self.path / CHUNKS):
            m = _CHUNK.match(entry.name)
            if m and int(m.group(1)) < self.sweep.n_chunks:
                done.add(int(m.group(1)))
        return done

    def write_chunk(self, index: int, runs: Any, paths: Any | None) -> None:
        """Keep chunk ``index``'s rows (and its trajectories): the paths first, so a chunk whose
        rows are on disk has its trajectories too."""
        if paths is not None:
            write_table(chunk_path(self.path, index, "paths"), paths)
        write_table(chunk_path(self.path, index), runs)

    def merge(self, status: dict[str, Any]) -> int:
        """Write results.parquet and results.csv (and paths.parquet, when trajectories are
        kept) from every chunk on disk (run order), one chunk in memory at a time, each file
        beside its name then renamed; then status.json. Returns the rows written."""
        import pyarrow.csv as pacsv
        import pyarrow.parquet as pq

        chunks = sorted(self.done_chunks())
        rows = 0
        if chunks:
            schema = pq.read_schema(chunk_path(self.path, chunks[0]))

            def write_results(parquet_file: Any) -> None:
                def write_both(csv_file: Any) -> None:  # one read of each chunk
                    nonlocal rows
                    with (
                        pq.ParquetWriter(parquet_file, schema, compression="zstd") as parquet,
                        pacsv.CSVWriter(csv_file, schema) as csv,
                    ):
                        for index in chunks:
                            table = pq.read_table(chunk_path(self.path, index))
                            parquet.write_table(table)
                            csv.write_table(table)
                            rows += table.num_rows

                atomic_write(self.path / RESULTS_CSV, _synced(write_both), binary=True)

            atomic_write(self.path / RESULTS_PARQUET, _synced(write_results), binary=True)
        kept = [i for i in chunks if chunk_path(self.path, i, "paths").is_file()]
        if kept:
            paths_schema = pq.read_schema(chunk_path(self.path, kept[0], "paths"))

            def write_paths(file: Any) -> None:
                with pq.ParquetWriter(file, paths_schema, compression="zstd") as parquet:
                    for index in kept:
                        parquet.write_table(pq.read_table(chunk_path(self.path, index, "paths")))

            atomic_write(self.path / PATHS_PARQUET, _synced(write_paths), binary=True)
        atomic_write_bytes(self.path / STATUS_JSON, json.dumps(status, indent=1).encode())
        return rows


def read_results(folder: str | Path) -> tuple[Sweep, Any]:
    """The sweep a results folder holds and its rows (a pyarrow Table, run order): the merged
    results, or every finished chunk when the merge has not happened. InputError otherwise."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    path = Path(folder)
    record = path / SWEEP_JSON
    if not record.is_file():
        raise InputError(
            str(path), None, "holds no sweep results (no sweep.json): run quadfield sweep --out"
        )
    sweep = sweep_from_json(record.read_text(), str(record))
    chunks = (
        sorted(
            int(m.group(1)) for m in (_CHUNK.match(e.name) for e in os.scandir(path / CHUNKS)) if m
        )
        if (path / CHUNKS).is_dir()
        else []
    )
    if not chunks:
        raise InputError(str(path), None, "holds no finished run yet")
    table = pa.concat_tables([pq.read_table(chunk_path(path, i)) for i in chunks])
    return sweep, table
