"""The study store: a zarr group that records each chunk as it finishes.

Layout of a store (zarr format 3, a directory)::

    X.zarr/
      zarr.json            group attributes (JSON): the study's spec and its SHA-256
      r, A1[0,0], ...      coordinates
      abscissa, ...        the variables, chunked like the work
      _progress/done       one boolean per chunk (its own zarr chunk: one small file each)
      _progress/<scalar>   0-d results computed once (e.g. a certified gamma)

A chunk's values are written before its ``done`` flag, and zarr writes every file
atomically (temporary file, then rename), so a run killed at any moment leaves a store in
which every flagged chunk is complete; re-running the same study computes only the chunks
not flagged.  ``xarray.open_zarr(X)`` reads the variables and coordinates (``_progress`` is
a subgroup, not part of the Dataset).

Resuming executes nothing from the store: only JSON metadata and attributes are parsed, and
before any chunk is read every array is checked to be a plain numeric array (float64,
int8, bool) with the expected shape, chunks and a codec from a short list (bytes, zstd,
gzip, blosc, crc32c, transpose).  A store made for a different study (another system,
grid, judge...) is refused rather than mixed.
"""

from __future__ import annotations

import hashlib
import json
import os
import warnings
from dataclasses import dataclass
import numpy as np

from .._errors import ValidationError

__all__ = ["Layout", "Variable", "MemoryStore", "ZarrStore", "open_store", "spec_hash",
           "STORE_FORMAT"]

STORE_FORMAT = "krasovskii-study/1"
_CODECS = {"bytes", "zstd", "gzip", "blosc", "crc32c", "transpose"}
_DTYPES = {"float64", "int64", "int8", "bool"}


def spec_hash(spec: dict) -> str:
    """SHA-256 of the canonical JSON of ``spec`` (floats by repr: exact)."""
    text = json.dumps(spec, sort_keys=True, separators=(",", ":"), allow_nan=True)
    return hashlib.sha256(text.encode()).hexdigest()


@dataclass(frozen=True)
class Layout:
    """A grid of ``shape`` points cut into chunks of ``chunks`` points per dimension."""

    shape: tuple
    chunks: tuple

    @property
    def grid(self) -> tuple:
        """Number of chunks along each dimension."""
        return tuple(-(-s // c) for s, c in zip(self.shape, self.chunks))

    @property
    def count(self) -> int:
        return int(np.prod(self.grid))

    def position(self, k: int) -> tuple:
        return tuple(int(i) for i in np.unravel_index(k, self.grid))

    def region(self, k: int) -> tuple:
        """The slices of chunk ``k`` in the grid."""
        return tuple(slice(i * c, min((i + 1) * c, s))
                     for i, c, s in zip(self.position(k), self.chunks, self.shape))


@dataclass(frozen=True)
class Variable:
    """A stored variable: the grid dimensions, then ``extra`` trailing ones."""

    name: str
    dtype: str
    fill: object
    description: str
    extra: tuple = ()  # (dim name, size) pairs after the grid dimensions


class _Base:
    def __init__(self, layout, dims, variables, coords, attrs, scalars):
        self.layout, self.dims = layout, tuple(dims)
        self.variables = {v.name: v for v in variables}
        self.coords = {name: np.asarray(vals) for name, vals in coords.items()}
        for name, vals in self.coords.items():
            if str(vals.dtype) not in ("float64", "int64") or vals.ndim != 1:
                raise ValidationError(f"coordinate {name}: expected a 1-D float64 or int64 array")
        self.attrs = {"krasovskii_store": STORE_FORMAT, **attrs}
        self.scalar_names = tuple(scalars)

    def _shape(self, v):
        return tuple(self.layout.shape) + tuple(n for _, n in v.extra)

    def _chunks(self, v):
        return tuple(self.layout.chunks) + tuple(n for _, n in v.extra)

    def _dims(self, v):
        return self.dims + tuple(d for d, _ in v.extra)

    def dataset(self):
        """The study as an :class:`xarray.Dataset` in memory."""
        import xarray as xr
        data = {name: (self._dims(v), self._read(name), {"description": v.description})
                for name, v in self.variables.items()}
        coords = {name: ((name,), np.asarray(vals)) for name, vals in self.coords.items()}
        return xr.Dataset(data, coords=coords, attrs=dict(self.attrs))


class MemoryStore(_Base):
    """The same interface in memory (no file): for studies without ``store``."""

    def __init__(self, layout, dims, variables, coords, attrs, scalars=()):
        super().__init__(layout, dims, variables, coords, attrs, scalars)
        self._data = {v.name: np.full(self._shape(v), v.fill, dtype=v.dtype) for v in variables}
        self.done = np.zeros(layout.count, dtype=bool)
        self._scalars = {}
        self.path = None

    def write(self, k, values: dict):
        reg = self.layout.region(k)
        for name, arr in values.items():
            self._data[name][reg] = arr
        self.done[k] = True

    def _read(self, name):
        return self._data[name].copy()

    def put_scalar(self, name, value):
        self._scalars[name] = float(value)

    def get_scalar(self, name):
        return self._scalars.get(name)


class ZarrStore(_Base):
    """A study in a zarr directory (see the module docstring)."""

    def __init__(self, path, layout, dims, variables, coords, attrs, scalars=(),
                 field="--out"):
        super().__init__(layout, dims, variables, coords, attrs, scalars)
        import zarr
        self.path = os.fspath(path)
        self.field = field
        fresh = not os.path.exists(self.path) or (os.path.isdir(self.path)
                                                  and not os.listdir(self.path))
        if not fresh:  # an empty folder (e.g. made by the command line's checks) is new
            self._group = self._open_existing(zarr)
        else:
            self._group = self._create(zarr)
        prog = self._group["_progress"]
        self._done = prog["done"]
        self.done = np.asarray(self._done[...], dtype=bool).reshape(-1)

    # ------------------------------------------------------------------ creating
    def _create(self, zarr):
        g = zarr.open_group(self.path, mode="w-", zarr_format=3,
                            attributes=self.attrs)
        for name, vals in self.coords.items():
            vals = np.asarray(vals)
            a = g.create_array(name, shape=vals.shape, dtype=str(vals.dtype), fill_value=0,
                               dimension_names=[name])
            a[...] = vals
        for v in self.variables.values():
            g.create_array(v.name, shape=self._shape(v), chunks=self._chunks(v), dtype=v.dtype,
                           fill_value=v.fill, dimension_names=list(self._dims(v)),
                           attributes={"description": v.description})
        prog = g.create_group("_progress")
        prog.create_array("done", shape=self.layout.grid, chunks=(1,) * len(self.layout.grid),
                          dtype="bool", fill_value=False)
        for name in self.scalar_names:
            prog.create_array(name, shape=(), dtype="float64", fill_value=np.nan)
            prog.create_array(name + "_done", shape=(), dtype="bool", fill_value=False)
        with warnings.catch_warnings():  # consolidated metadata is a zarr-python extension
            warnings.simplefilter("ignore")
            zarr.consolidate_metadata(self.path)
        return zarr.open_group(self.path, mode="r+", use_consolidated=False)

    # ------------------------------------------------------------------ resuming
    def _fail(self, why):
        raise ValidationError(f"{self.field}: {self.path}: {why}")

    def _json(self, *parts):
        path = os.path.join(self.path, *parts, "zarr.json")
        try:
            with open(path, "rb") as fh:
                doc = json.loads(fh.read().decode("utf-8"))
        except FileNotFoundError:
            where = "/".join(parts) or "the group"
            self._fail(f"has no metadata for {where} (not a krasovskii study store, or damaged)")
        except (OSError, UnicodeDecodeError, ValueError) as exc:
            self._fail(f"unreadable metadata {os.path.relpath(path, self.path)} "
                       f"({type(exc).__name__})")
        if not isinstance(doc, dict) or doc.get("zarr_format") != 3:
            self._fail(f"{os.path.relpath(path, self.path)} is not zarr format 3 metadata")
        return doc

    def _open_existing(self, zarr):
        if not os.path.isdir(self.path) or not os.path.isfile(os.path.join(self.path, "zarr.json")):
            self._fail("exists and is not a krasovskii study store (zarr format 3); choose "
                       "another path or remove it")
        # plain JSON first: nothing of the store reaches zarr before it is checked
        top = self._json()
        attrs = top.get("attributes") or {}
        if top.get("node_type") != "group" or attrs.get("krasovskii_store") != STORE_FORMAT:
            self._fail(f"is not a krasovskii study store (format {STORE_FORMAT}); choose "
                       "another path or remove it")
        if attrs.get("spec_sha256") != self.attrs.get("spec_sha256"):
            old = attrs.get("study", "study")
            self._fail(f"holds a different {old} (its system, grid or options differ from "
                       "this one); choose another --out or remove the store to start over")
        expected = {(name,): ((len(vals),), (len(vals),), str(np.asarray(vals).dtype))
                    for name, vals in self.coords.items()}
        for v in self.variables.values():
            expected[(v.name,)] = (self._shape(v), self._chunks(v), v.dtype)
        expected[("_progress", "done")] = (self.layout.grid, (1,) * len(self.layout.grid),
                                           "bool")
        for name in self.scalar_names:
            expected[("_progress", name)] = ((), (), "float64")
            expected[("_progress", name + "_done")] = ((), (), "bool")
        consolidated = (top.get("consolidated_metadata") or {}).get("metadata") or {}
        for parts, want in expected.items():
            self._check_array("/".join(parts), self._json(*parts), want)
            if "/".join(parts) in consolidated:  # the copy xarray.open_zarr reads
                self._check_array("/".join(parts), consolidated["/".join(parts)], want)
        try:
            return zarr.open_group(self.path, mode="r+", use_consolidated=False)
        except Exception as exc:  # noqa: BLE001 -- any unreadable metadata is a bad store
            self._fail(f"unreadable store ({type(exc).__name__}: "
                       f"{' '.join(str(exc).split())[:120]})")

    def _check_array(self, name, doc, want):
        shape, chunks, dtype = want
        if not isinstance(doc, dict) or doc.get("node_type") != "array":
            self._fail(f"{name!r} is not an array (damaged store)")
        codecs = doc.get("codecs")
        names = {c.get("name") if isinstance(c, dict) else repr(c)
                 for c in codecs} if isinstance(codecs, list) else {repr(codecs)}
        if not names <= _CODECS:
            self._fail(f"array {name!r} uses codecs {sorted(names - _CODECS)} outside "
                       f"{sorted(_CODECS)}; refusing to read it")
        dt = doc.get("data_type")
        if not isinstance(dt, str) or dt not in _DTYPES or dt != dtype:
            self._fail(f"array {name!r} has data type {dt!r}, expected {dtype}")
        grid = doc.get("chunk_grid") or {}
        got_chunks = (grid.get("configuration") or {}).get("chunk_shape")
        if (grid.get("name") != "regular" or list(doc.get("shape") or ()) != list(shape)
                or list(got_chunks or ()) != list(chunks)):
            self._fail(f"array {name!r} has shape {doc.get('shape')} and chunks {got_chunks}, "
                       f"expected {list(shape)} and {list(chunks)}")

    # ------------------------------------------------------------------ writing
    def write(self, k, values: dict):
        reg = self.layout.region(k)
        for name, arr in values.items():
            self._group[name][reg] = arr
        self._done[self.layout.position(k)] = True  # after the values: see the docstring
        self.done[k] = True

    def _read(self, name):
        return np.asarray(self._group[name][...])

    def put_scalar(self, name, value):
        prog = self._group["_progress"]
        prog[name][...] = float(value)
        prog[name + "_done"][...] = True

    def get_scalar(self, name):
        prog = self._group["_progress"]
        if bool(prog[name + "_done"][...]):
            return float(prog[name][...])
        return None


def open_store(path, layout, dims, variables, coords, attrs, *, scalars=(), field="--out"):
    """A :class:`ZarrStore` at ``path`` (created, or resumed), or a :class:`MemoryStore`
    when ``path`` is None."""
    if path is None:
        return MemoryStore(layout, dims, variables, coords, attrs, scalars)
    return ZarrStore(path, layout, dims, variables, coords, attrs, scalars, field=field)

