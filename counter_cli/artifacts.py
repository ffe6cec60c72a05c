"""Versioned artifacts: the header every stage writes, atomic writes, and reading headers back.

Every file a stage writes carries a header::

    {"format": "counter.roads", "schema_version": 1, "producer": "counter 0.1.0",
     "inputs": [{"role": "city", "path": "city.glb", "sha256": "..."}], "params": {...}}

Where it lives depends on the container (see docs/FORMATS.md): the ``counter`` member of a
GeoJSON or JSON document, ``scenes[0].extras.counter`` of a glTF binary, the ``counter`` global
attribute (JSON text) of a NetCDF file, the top level of a TOML file.

Input paths are stored relative to the directory of the file being written (POSIX separators),
so the same pipeline run into two folders gives byte-identical files. There are no timestamps.
Writes go to a temporary file in the destination folder and are renamed into place only when
complete, so a stage that fails leaves nothing behind.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import struct
import tempfile
import tomllib
from collections.abc import Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any

import counter_cli
from counter_cli import interrupts, outputs
from counter_cli.errors import FormatError, InputError

HEADER_KEY = "counter"
_CHUNK_BYTES = 1 << 20


def sha256_file(path: str | os.PathLike[str]) -> str:
    """Hex SHA-256 of a file's bytes, read in 1 MiB chunks."""
    digest = hashlib.sha256()
    try:
        with open(path, "rb") as f:
            while chunk := f.read(_CHUNK_BYTES):
                digest.update(chunk)
    except OSError as exc:
        raise InputError(f"cannot read: {exc.strerror or exc}", path) from exc
    return digest.hexdigest()


def sha256_tree(path: str | os.PathLike[str]) -> str:
    """Hex SHA-256 over a folder: every file's relative POSIX path and sha256, in sorted order.

    For inputs that are folders (an OpenFOAM case). Hidden files and folders are skipped.
    """
    root = Path(path)
    digest = hashlib.sha256()
    files = sorted(
        p for p in root.rglob("*")
        if p.is_file() and not any(part.startswith(".") for part in p.relative_to(root).parts)
    )
    for p in files:
        digest.update(p.relative_to(root).as_posix().encode("utf-8") + b"\0")
        digest.update(sha256_file(p).encode("ascii") + b"\n")
    return digest.hexdigest()


def sha256_path(path: str | os.PathLike[str]) -> str:
    """:func:`sha256_file` for a file, :func:`sha256_tree` for a folder."""
    return sha256_tree(path) if Path(path).is_dir() else sha256_file(path)


def _relative_posix(path: Path, start: Path) -> str:
    return Path(os.path.relpath(path.resolve(), start.resolve())).as_posix()


def make_header(
    fmt: str,
    schema_version: int,
    output: str | os.PathLike[str],
    inputs: Mapping[str, str | os.PathLike[str]] | None = None,
    params: Mapping[str, Any] | None = None,
) -> dict[str, Any]:
    """Build the header for an artifact about to be written at ``output``.

    ``inputs`` maps a role ("city", "roads", ...) to an input path; each is hashed and recorded
    relative to ``output``'s directory. ``params`` must be JSON-serialisable.
    """
    out_dir = Path(output).parent
    records = [
        {"role": role, "path": _relative_posix(Path(p), out_dir), "sha256": sha256_path(p)}
        for role, p in (inputs or {}).items()
    ]
    return {
        "format": fmt,
        "schema_version": int(schema_version),
        "producer": counter_cli.PRODUCER,  # looked up on first use (counter_cli.__getattr__)
        "inputs": records,
        "params": json.loads(json.dumps(dict(params or {}))),
    }


def check_header(
    header: Mapping[str, Any] | None,
    fmt: str,
    versions: int | Sequence[int],
    path: str | os.PathLike[str],
) -> dict[str, Any]:
    """Refuse a header whose format or schema version this reader does not understand."""
    known = (versions,) if isinstance(versions, int) else tuple(versions)
    want = f"{fmt} version {'/'.join(str(v) for v in known)}"
    if not isinstance(header, Mapping) or "format" not in header:
        raise FormatError(f"expected {want}, found a file without a counter header", path)
    found_fmt = header.get("format")
    found_ver = header.get("schema_version")
    if found_fmt != fmt or found_ver not in known:
        raise FormatError(f"expected {want}, found {found_fmt} version {found_ver}", path)
    return dict(header)


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike[str]) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; rename it onto ``path`` if the block succeeds.

    For libraries that insist on writing by file name (NetCDF, Rerun, image writers). On any
    exception the temporary file is removed and ``path`` is left as it was.
    """
    target = Path(path)
    outputs.make_parents(target)
    try:
        fd, tmp_name = tempfile.mkstemp(dir=target.parent, prefix=f".{target.name}.",
                                        suffix=".tmp")
    except OSError as exc:
        raise outputs.oserror_line(exc) or InputError("cannot write", target) from exc
    os.close(fd)
    tmp = Path(tmp_name)
    try:
        yield tmp
        with open(tmp, "rb+") as f:
            os.fsync(f.fileno())
        # mkstemp creates 0600; give the file the mode a plain open() would have.
        os.chmod(tmp, 0o666 & ~current_umask())
        # An interrupt that a library swallowed while the file was made still stops it here.
        interrupts.check()
        os.replace(tmp, target)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def current_umask() -> int:
    """The process umask (set and restored at once: os.umask is the only way to read it)."""
    mask = os.umask(0)
    os.umask(mask)
    return mask


def write_bytes_atomic(path: str | os.PathLike[str], data: bytes) -> None:
    """Write ``data`` to ``path`` atomically."""
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)


def dumps_json(obj: Any) -> str:
    """Canonical JSON text used for every JSON artifact: stable, compact, newline-terminated."""
    return json.dumps(obj, ensure_ascii=False, separators=(",", ":"), allow_nan=False) + "\n"


def write_json_atomic(path: str | os.PathLike[str], obj: Any) -> None:
    """Write a JSON document atomically in the canonical form."""
    write_bytes_atomic(path, dumps_json(obj).encode("utf-8"))


def read_text(path: str | os.PathLike[str]) -> str:
    """A UTF-8 text file's contents (a leading byte-order mark is dropped).

    A missing or unreadable file, or one that is not UTF-8, is an :class:`InputError`.
    """
    p = Path(path)
    try:
        return p.read_text(encoding="utf-8-sig")
    except FileNotFoundError as exc:
        raise InputError("no such file", p) from exc
    except IsADirectoryError as exc:
        raise InputError("is a directory, not a file", p) from exc
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"cannot read as UTF-8 text: {exc}", p) from exc


def load_json(path: str | os.PathLike[str]) -> Any:
    """Read a JSON file; a missing, empty or malformed file is an :class:`InputError`."""
    p = Path(path)
    text = read_text(p)
    if not text.strip():
        raise InputError("file is empty", p)
    try:
        return json.loads(text)
    except json.JSONDecodeError as exc:
        raise InputError(f"not valid JSON: {exc.msg} at line {exc.lineno}", p) from exc


def toml_or_text(text: str) -> Any:
    """A command-line value (``--set name=VALUE``): read as a TOML value (``6``, ``true``,
    ``[1, 2]``, ``"text"``), or else the text itself (``line-of-sight``)."""
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


def load_toml(path: str | os.PathLike[str]) -> dict[str, Any]:
    """Read a TOML file; a missing, empty, non-UTF-8 or malformed file is an
    :class:`InputError`."""
    p = Path(path)
    try:
        with open(p, "rb") as f:
            data = f.read()
        if not data.strip():
            raise InputError("file is empty", p)
        return tomllib.loads(data.decode("utf-8-sig"))
    except FileNotFoundError as exc:
        raise InputError("no such file", p) from exc
    except IsADirectoryError as exc:
        raise InputError("is a directory, not a file", p) from exc
    except UnicodeDecodeError as exc:
        raise InputError(f"not a TOML file: not UTF-8 text (byte {exc.start})", p) from exc
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"not valid TOML: {exc}", p) from exc
    except OSError as exc:
        raise InputError(f"cannot read: {exc.strerror or exc}", p) from exc


# --- reading headers back from any container -------------------------------------------------

GLB_MAGIC = b"glTF"
GLB_JSON_CHUNK = 0x4E4F534A


def read_glb_json(path: str | os.PathLike[str]) -> dict[str, Any]:
    """The JSON chunk of a glTF binary file (the scene description, without the buffers)."""
    p = Path(path)
    try:
        with open(p, "rb") as f:
            head = f.read(20)
            if len(head) < 20 or head[:4] != GLB_MAGIC:
                raise InputError("not a glTF binary (.glb) file", p)
            _, _, total, chunk_len, chunk_type = struct.unpack("<4sIIII", head)
            if chunk_type != GLB_JSON_CHUNK:
                raise InputError("glTF binary has no JSON chunk first", p)
            body = f.read(chunk_len)
            if len(body) < chunk_len or p.stat().st_size < total:
                raise InputError("glTF binary is truncated", p)
    except FileNotFoundError as exc:
        raise InputError("no such file", p) from exc
    try:
        doc = json.loads(body.decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise InputError("glTF binary has a malformed JSON chunk", p) from exc
    if not isinstance(doc, dict):
        raise InputError("glTF binary's JSON chunk is not an object", p)
    return doc


def save_figure_png(figure: Any, path: str | os.PathLike[str], header: Mapping[str, Any]) -> None:
    """Save a matplotlib figure as PNG (atomically) with ``header`` in a ``counter`` text chunk.

    matplotlib's default Software chunk is dropped, so the bytes do not depend on its version.
    """
    with atomic_path(path) as tmp:
        figure.savefig(tmp, format="png",
                       metadata={"Software": None, HEADER_KEY: dumps_json(dict(header)).strip()})


def read_png_text(path: str | os.PathLike[str], key: str = HEADER_KEY) -> str | None:
    """The text of a PNG's ``tEXt`` chunk named ``key``, or None."""
    p = Path(path)
    try:
        data = p.read_bytes()
    except OSError as exc:
        raise InputError(f"cannot read: {exc.strerror or exc}", p) from exc
    if data[:8] != b"\x89PNG\r\n\x1a\n":
        raise InputError("not a PNG file", p)
    i, tag = 8, key.encode("latin-1") + b"\0"
    while i + 8 <= len(data):
        n = int.from_bytes(data[i : i + 4], "big")
        kind, body = data[i + 4 : i + 8], data[i + 8 : i + 8 + n]
        if kind == b"tEXt" and body.startswith(tag):
            return body[len(tag) :].decode("latin-1")
        i += 12 + n
    return None


def read_header(path: str | os.PathLike[str]) -> dict[str, Any] | None:
    """Return the counter header of any artifact, or None when the file carries none.

    A header that is there but is not a JSON object (or whose ``inputs`` is not a list of
    objects) is an :class:`InputError`, so callers can rely on its shape.
    """
    return _header_object(_raw_header(Path(path)), Path(path))


def _header_object(header: Any, p: Path) -> dict[str, Any] | None:
    if header is None:
        return None
    if not isinstance(header, dict):
        found = type(header).__name__
        raise InputError(f"its counter header is not a JSON object (found {found})", p)
    inputs = header.get("inputs", [])
    if not isinstance(inputs, list) or not all(isinstance(r, dict) for r in inputs):
        raise InputError("its counter header's 'inputs' is not a list of objects", p)
    return header


def _raw_header(p: Path) -> Any:
    if not p.is_file():
        raise InputError("no such file", p)
    suffix = p.suffix.lower()
    doc: Any  # JSON of any shape, checked below
    if suffix == ".glb":
        doc = read_glb_json(p)
        scenes: Any = doc.get("scenes")
        index = doc.get("scene", 0)
        ok = isinstance(scenes, list) and isinstance(index, int) and 0 <= index < len(scenes)
        extras = scenes[index].get("extras") if ok and isinstance(scenes[index], dict) else None
        return extras.get(HEADER_KEY) if isinstance(extras, dict) else None
    if suffix in (".json", ".geojson"):
        doc = load_json(p)
        return doc.get(HEADER_KEY) if isinstance(doc, dict) else None
    if suffix == ".jsonl":
        try:
            with open(p, encoding="utf-8") as f:
                first = f.readline()
            doc = json.loads(first) if first.strip() else None
        except OSError as exc:
            raise InputError(f"cannot read: {exc.strerror or exc}", p) from exc
        except (UnicodeDecodeError, json.JSONDecodeError) as exc:
            raise InputError("first line is not JSON", p) from exc
        return doc.get(HEADER_KEY) if isinstance(doc, dict) else None
    if suffix == ".toml":
        doc = load_toml(p)
        if "schema_version" not in doc:
            return None
        return {k: doc[k] for k in ("format", "schema_version") if k in doc}
    if suffix == ".nc":
        return _read_netcdf_header(p)
    if suffix == ".png":
        text = read_png_text(p)
        try:
            return None if text is None else json.loads(text)
        except json.JSONDecodeError as exc:
            raise InputError("PNG 'counter' text is not JSON", p) from exc
    raise InputError(f"cannot inspect files of type '{suffix or '(none)'}'", p)


def _read_netcdf_header(p: Path) -> dict[str, Any] | None:
    import h5netcdf  # deferred: only NetCDF users pay for the import

    try:
        with h5netcdf.File(p, "r") as f:
            raw = f.attrs.get(HEADER_KEY)
    except OSError as exc:
        raise InputError(f"not a readable NetCDF-4 file: {exc}", p) from exc
    if raw is None:
        return None
    if isinstance(raw, bytes):
        raw = raw.decode("utf-8")
    try:
        return json.loads(str(raw))
    except json.JSONDecodeError as exc:
        raise InputError("NetCDF 'counter' attribute is not JSON", p) from exc
