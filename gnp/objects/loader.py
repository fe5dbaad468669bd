"""External meshes (docs/design.md §1): mesh collections as they come (YCB, ShapeNet, ACRONYM…).

`load_mesh_dir` walks a folder and everything below it and finds the objects in it:
- each URDF is one object: its single link's collision geometry (else its visual geometry), with
  the `<mesh scale="…">` and the geometry's `<origin>` applied; mesh files that a URDF refers to
  (collision or visual, anywhere in the collection) are not objects of their own;
- each other mesh file (OBJ, STL, PLY, GLB) is one object.
So YCB (`002_master_chef_can/google_16k/textured.obj`), ShapeNet
(`02876657/1a7b…/models/model_normalized.obj`) and pybullet's `random_urdfs/000/000.urdf` are
read as they are unpacked. An object's id is its path relative to the folder, without the
extension (`002_master_chef_can/google_16k/textured`, `000/000`; in a flat folder, the file stem):
unique within the collection and unchanged when files are added elsewhere. Objects come in the
order of those relative paths.

Cheap repairs come first; what is still unusable becomes a `Rejection` with the file and the
reason. Rejected: unreadable, empty, non-finite, degenerate, not watertight or too large meshes,
unsupported formats, broken or multi-link URDFs, a second file of the same id (the same stem in
another format in one folder) and a second file of the same shape (the same mesh saved twice,
such as YCB's `textured.obj` and `nontextured.ply`). Skipped without a word: hidden files and
folders, material and texture companions (`.mtl`, images) and the meshes URDFs refer to. Each
geometry is centred on its bounding box and gets convex collision parts from `convex_parts`.

Collections of any size: `index_mesh_dir` lists the candidate files (names, sizes, the meshes
URDFs refer to) without reading a mesh, and `MeshCollection` loads, repairs and decomposes files in
that order only until it has as many geometries as asked for. What rejects a file is as before and
depends only on it and the files before it, so geometry i is the i-th usable file however many are
asked for. Given a cache folder, what each file became is kept there under its content digest.
"""

from __future__ import annotations

import functools
import hashlib
import json
import os
import zipfile
from dataclasses import dataclass
from importlib import metadata
from pathlib import Path

import numpy as np
import trimesh

from gnp.atomic import open_atomic
from gnp.objects.decompose import CONVEX_TOLERANCE, VHACD_PARAMS, convex_parts
from gnp.objects.files import read_mesh, read_urdf, urdf_references
from gnp.objects.geometry import MAX_DIMENSION, Geometry, GeometryError, check_geometry

FAMILY = "meshes"
MESH_EXTENSIONS = frozenset({".obj", ".stl", ".ply", ".glb"})
COMPANION_EXTENSIONS = frozenset({".mtl", ".png", ".jpg", ".jpeg", ".tga", ".bmp", ".tif", ".tiff",
                                  ".gif", ".webp"})
"""Material and texture files that accompany OBJ/GLB meshes: skipped, not rejected."""
SAME_SHAPE_DECIMALS = 5
"""Two meshes whose extents, cube root of volume and square root of area agree to this many
decimals of a metre (10 µm) are the same shape: the later file is rejected as a duplicate."""


@dataclass(frozen=True)
class Rejection:
    """A file that did not become a geometry, and why."""

    path: Path
    reason: str


def _centred(mesh: trimesh.Trimesh, name: str) -> trimesh.Trimesh:
    """The mesh moved to the centre of its faces' bounding box, once its coordinates are checked.

    Done before `_repair`: vertex merging rounds coordinates to integers, which silently breaks
    on non-finite, huge (1e30) or far-off-origin coordinates.
    """
    if len(mesh.faces) == 0:
        raise GeometryError(f"{name}: empty mesh (no triangles)")
    if not np.all(np.isfinite(mesh.vertices)):
        raise GeometryError(f"{name}: non-finite vertex coordinates")
    points = mesh.vertices[mesh.faces.ravel()]
    low, high = points.min(axis=0), points.max(axis=0)
    largest = float(np.max(high - low))
    if largest > MAX_DIMENSION + 1e-9:
        raise GeometryError(
            f"{name}: too large (largest dimension {largest:.3f} m > {MAX_DIMENSION} m)"
        )
    mesh.apply_translation(-(low + high) / 2)
    return mesh


def _repair(mesh: trimesh.Trimesh, name: str) -> trimesh.Trimesh:
    """Cheap repairs: merge vertices, drop degenerate and duplicate faces, fill small holes,
    make winding consistent and normals point outwards."""
    mesh = trimesh.Trimesh(vertices=mesh.vertices, faces=mesh.faces, process=True)
    mesh.update_faces(mesh.nondegenerate_faces())
    if len(mesh.faces) == 0:
        raise GeometryError(f"{name}: degenerate (every triangle has zero area)")
    mesh.update_faces(mesh.unique_faces())
    mesh.remove_unreferenced_vertices()
    if not mesh.is_watertight:
        trimesh.repair.fill_holes(mesh)
    trimesh.repair.fix_normals(mesh)
    return mesh


def _load_mesh(path: Path, name: str) -> trimesh.Trimesh:
    """The checked, repaired and centred mesh of one file (`name`: its path in the collection)."""
    if path.stat().st_size == 0:
        raise GeometryError(f"{name}: empty file")
    mesh = read_urdf(path, name) if path.suffix.lower() == ".urdf" else read_mesh(path, name)
    mesh = _repair(_centred(mesh, name), name)
    check_geometry(mesh, name)
    mesh.apply_translation(-mesh.bounds.mean(axis=0))  # repairs may drop extreme vertices
    return mesh


def _shape_key(mesh: trimesh.Trimesh) -> tuple[float, ...]:
    """What two files of the same mesh share: extents, ∛volume and √area (metres, rounded)."""
    sizes = [*mesh.extents, abs(mesh.volume) ** (1 / 3), mesh.area ** 0.5]
    return tuple(np.round(np.asarray(sizes, dtype=float), SAME_SHAPE_DECIMALS).tolist())


def _walk(directory: Path) -> tuple[list[Path], list[Rejection]]:
    """Every non-hidden file below `directory` (symbolic links followed once), in the order of
    their relative paths, and a rejection for each folder that could not be listed."""
    files: list[Path] = []
    unreadable: list[Rejection] = []
    seen: set[str] = set()

    def failed(error: OSError) -> None:
        folder = Path(error.filename or directory)
        unreadable.append(Rejection(folder, f"{_name(folder, directory)}: folder cannot be read "
                                            f"({error.strerror or error})"))

    for top, dirs, names in os.walk(directory, onerror=failed, followlinks=True):
        real = os.path.realpath(top)
        if real in seen:  # a link back to a folder already walked
            dirs[:] = []
            continue
        seen.add(real)
        dirs[:] = sorted(d for d in dirs if not d.startswith("."))
        files.extend(Path(top) / n for n in names
                     if not n.startswith(".") and (Path(top) / n).is_file())
    files.sort(key=lambda p: p.relative_to(directory).parts)
    return files, unreadable


def _name(path: Path, directory: Path) -> str:
    """A file's path relative to the collection folder, as messages show it."""
    try:
        return path.relative_to(directory).as_posix() if path != directory else directory.name
    except ValueError:
        return str(path)


@dataclass(frozen=True)
class IndexedFile:
    """One file of a collection as the index lists it: read no further than its name, its size and
    (for a URDF) the mesh files it names."""

    path: Path
    name: str
    """Its path relative to the collection folder, as messages show it."""
    geometry_id: str
    size: int
    mtime_ns: int
    references: tuple[Path, ...] = ()
    """A URDF's mesh files (resolved), whose content goes into its digest."""
    rejection: str | None = None
    """Why the file is no object, when its name says so (an unsupported format)."""


@dataclass(frozen=True)
class MeshIndex:
    """The candidate files of a mesh collection in the order of their relative paths, and the
    folders that could not be listed; no mesh is read to make it."""

    directory: Path
    files: tuple[IndexedFile, ...]
    unreadable: tuple[Rejection, ...]


def index_mesh_dir(path: str | Path) -> MeshIndex:
    """List a collection's candidate object files without loading any mesh (URDFs are parsed as
    XML, to skip the meshes they refer to)."""
    directory = Path(path)
    if not directory.exists():
        raise FileNotFoundError(f"mesh directory not found: {directory}")
    if not directory.is_dir():
        raise NotADirectoryError(f"mesh directory is not a directory: {directory}")
    files, unreadable = _walk(directory)
    refs = {p: urdf_references(p) for p in files if p.suffix.lower() == ".urdf"}
    referenced = set().union(*refs.values())
    entries = []
    for file in files:
        suffix = file.suffix.lower()
        if suffix in COMPANION_EXTENSIONS or (suffix != ".urdf" and file.resolve() in referenced):
            continue
        name = _name(file, directory)
        rejection = None
        if suffix not in MESH_EXTENSIONS | {".urdf"}:
            rejection = f"{name}: unsupported format {file.suffix or '(no extension)'}"
        stat = file.stat()
        entries.append(IndexedFile(
            file, name, file.relative_to(directory).with_suffix("").as_posix(), stat.st_size,
            stat.st_mtime_ns, tuple(sorted(refs.get(file, ()))), rejection))
    return MeshIndex(directory, tuple(entries), tuple(unreadable))


MESH_CACHE_VERSION = "1"
"""Bump when loading, repairing or decomposing changes what a file becomes: the version is part
of every cache key, so old entries are no longer found."""


@functools.cache
def _cache_salt() -> bytes:
    """What besides a file's bytes decides its geometry: this code's version, its constants and
    the libraries that repair and decompose."""
    try:
        pybullet_version = metadata.version("pybullet")
    except metadata.PackageNotFoundError:
        pybullet_version = "?"
    return json.dumps([MESH_CACHE_VERSION, trimesh.__version__, pybullet_version, VHACD_PARAMS,
                       CONVEX_TOLERANCE, SAME_SHAPE_DECIMALS, MAX_DIMENSION]).encode()


def file_digest(entry: IndexedFile) -> str:
    """The content digest of one indexed file: its format and bytes, and for a URDF the relative
    path and bytes of each mesh file it refers to. OSError if a file cannot be read."""
    h = hashlib.sha256(_cache_salt())
    files = [(entry.path.suffix.lower(), entry.path)]
    files += [(os.path.relpath(r, entry.path.parent), r) for r in entry.references]
    for label, file in files:
        data = file.read_bytes()
        h.update(f"\0{label}\0{len(data)}\0".encode())
        h.update(data)
    return h.hexdigest()


@dataclass
class _Processed:
    """What one file became, independent of the rest of the collection: a load error, or its
    repaired mesh and shape key, then its convex parts or the error that decomposing gave."""

    load_error: str | None = None
    mesh: trimesh.Trimesh | None = None
    key: tuple[float, ...] | None = None
    parts: tuple[trimesh.Trimesh, ...] | None = None
    parts_error: str | None = None


def _unnamed(reason: str | None, name: str) -> list | None:
    """A reason as the cache keeps it, without the file name it starts with (an entry serves any
    file of its bytes): [text, whether the name was taken off]."""
    if reason is None:
        return None
    prefix = f"{name}: "
    return [reason[len(prefix):], True] if reason.startswith(prefix) else [reason, False]


def _named(stored: list | None, name: str) -> str | None:
    """A kept reason for the file `name`."""
    if stored is None:
        return None
    text, named = stored
    return f"{name}: {text}" if named else text


class _Cache:
    """Processed files on disk, one `.npz` per content digest (`DIGEST[:2]/DIGEST.npz`), each
    written atomically; an entry that cannot be read is treated as missing, and so is one whose
    reason names the file it was made from (a reader's error quoting the path) for another file."""

    def __init__(self, root: Path) -> None:
        self.root = root

    def path(self, digest: str) -> Path:
        return self.root / digest[:2] / f"{digest}.npz"

    @staticmethod
    def _meta(z: np.lib.npyio.NpzFile, file: IndexedFile) -> dict | None:
        meta = json.loads(str(z["meta"]))
        source, name = meta["made_from"]
        if source != str(file.path):
            reasons = [r[0] for r in (meta["load_error"], meta["parts_error"]) if r is not None]
            if any(source in r or name in r for r in reasons):
                return None
        return meta | {"load_error": _named(meta["load_error"], file.name),
                       "parts_error": _named(meta["parts_error"], file.name)}

    def meta(self, digest: str, file: IndexedFile) -> dict | None:
        """What the file became, without reading its arrays: `load_error`, `parts_error` (named
        for `file`), `key` and `parts` (how many, None if not decomposed)."""
        try:
            with np.load(self.path(digest), allow_pickle=False) as z:
                return self._meta(z, file)
        except (OSError, ValueError, KeyError, zipfile.BadZipFile):
            return None

    def read(self, digest: str, file: IndexedFile) -> _Processed | None:
        try:
            with np.load(self.path(digest), allow_pickle=False) as z:
                meta = self._meta(z, file)
                if meta is None:
                    return None
                out = _Processed(meta["load_error"])
                if out.load_error is not None:
                    return out
                out.mesh = trimesh.Trimesh(z["mesh_vertices"], z["mesh_faces"], process=False)
                out.key = tuple(meta["key"])
                out.parts_error = meta["parts_error"]
                if meta["parts"] is not None:
                    out.parts = tuple(trimesh.Trimesh(z[f"part{i}_vertices"], z[f"part{i}_faces"],
                                                      process=False) for i in range(meta["parts"]))
                return out
        except (OSError, ValueError, KeyError, zipfile.BadZipFile):
            return None

    def write(self, digest: str, file: IndexedFile, done: _Processed) -> None:
        """Store `done` (best effort: a cache that cannot be written is only slower)."""
        meta = {"load_error": _unnamed(done.load_error, file.name),
                "parts_error": _unnamed(done.parts_error, file.name),
                "key": list(done.key) if done.key is not None else None,
                "parts": len(done.parts) if done.parts is not None else None,
                "made_from": [str(file.path), file.name]}
        arrays = {"meta": np.array(json.dumps(meta))}
        if done.mesh is not None:
            arrays |= {"mesh_vertices": np.asarray(done.mesh.vertices),
                       "mesh_faces": np.asarray(done.mesh.faces)}
        for i, part in enumerate(done.parts or ()):
            arrays |= {f"part{i}_vertices": np.asarray(part.vertices),
                       f"part{i}_faces": np.asarray(part.faces)}
        final = self.path(digest)
        try:
            final.parent.mkdir(parents=True, exist_ok=True)
            with open_atomic(final, "wb") as f:
                np.savez(f, **arrays)
        except OSError:
            pass


class MeshCollection:
    """A mesh collection that loads, repairs and decomposes only the files asked for.

    Geometry i is the i-th usable file in the index's order: files are examined one after another,
    from the first, until as many usable ones are found as asked for, so a file after them is never
    read. Whether a file is usable depends only on it and the files before it (a second file of an
    id or a shape is rejected), so the first n geometries are the same however many are asked for.
    With `cache`, what each file became (its mesh and convex parts, or its rejection) is kept in
    that folder under the file's content digest (`file_digest`) and read back instead of loading
    it again; a changed file has another digest, so its old entry is not used.
    """

    def __init__(self, path: str | Path, cache: str | Path | None = None) -> None:
        self.index = index_mesh_dir(path)
        self._cache = _Cache(Path(cache)) if cache is not None else None
        self._next = 0  # the next index entry to examine
        self._usable: list[tuple[IndexedFile, str | None]] = []  # (file, digest) of each geometry
        self._loaded: dict[int, Geometry] = {}
        self._rejections: list[Rejection] = list(self.index.unreadable)
        self._ids: dict[str, str] = {}
        self._shapes: dict[tuple[float, ...], str] = {}
        self.loads = 0
        """How many files were read and processed (not found in the cache)."""

    @property
    def directory(self) -> Path:
        return self.index.directory

    @property
    def complete(self) -> bool:
        """Whether every indexed file has been examined."""
        return self._next >= len(self.index.files)

    def rejections(self) -> list[Rejection]:
        """The rejections of the files examined so far, in index order."""
        return list(self._rejections)

    def usable(self, count: int | None = None) -> int:
        """How many geometries the collection offers, up to `count` (None: all of them): the
        files are examined until that many are found or the collection ends."""
        while (count is None or len(self._usable) < count) and not self.complete:
            self._examine(self.index.files[self._next])
            self._next += 1
        return len(self._usable) if count is None else min(count, len(self._usable))

    def geometry(self, index: int) -> Geometry:
        """Geometry `index` of the collection; IndexError if it has fewer usable files."""
        if index < 0 or self.usable(index + 1) <= index:
            raise IndexError(f"{self.directory}: geometry {index} asked for, "
                             f"{len(self._usable)} usable meshes")
        if index not in self._loaded:
            file, digest = self._usable[index]
            done = self._read(file, digest)
            if done is None or done.parts is None:  # the entry went missing since
                done = self._decompose(file, self._load(file))
                self._write(file, digest, done)
            if done.parts is None:  # the file changed since it was examined
                raise GeometryError(done.load_error or done.parts_error or file.name)
            self._loaded[index] = self._geometry(file, done)
        return self._loaded[index]

    def geometries(self, count: int | None = None) -> list[Geometry]:
        """The first `count` geometries (None: all), loaded."""
        return [self.geometry(i) for i in range(self.usable(count))]

    @staticmethod
    def _geometry(file: IndexedFile, done: _Processed) -> Geometry:
        return Geometry(file.geometry_id, FAMILY, done.mesh, done.parts, meta={"source": str(file.path)})

    def _load(self, file: IndexedFile) -> _Processed:
        """Read, check, repair and centre one file (`loads` counts these)."""
        self.loads += 1
        try:
            mesh = _load_mesh(file.path, file.name)
            return _Processed(mesh=mesh, key=_shape_key(mesh))
        except GeometryError as e:
            return _Processed(load_error=str(e))

    @staticmethod
    def _decompose(file: IndexedFile, done: _Processed) -> _Processed:
        """`done` with its convex parts (or the reason there are none), if its mesh loaded."""
        if done.load_error is None and done.parts is None and done.parts_error is None:
            try:
                done.parts = convex_parts(done.mesh, file.name)
            except GeometryError as e:
                done.parts_error = str(e)
        return done

    def _digest(self, file: IndexedFile) -> str | None:
        try:
            return file_digest(file) if self._cache else None
        except OSError:
            return None

    def _read(self, file: IndexedFile, digest: str | None) -> _Processed | None:
        return self._cache.read(digest, file) if self._cache and digest else None

    def _write(self, file: IndexedFile, digest: str | None, done: _Processed) -> None:
        if self._cache and digest:
            self._cache.write(digest, file, done)

    def _reject(self, file: IndexedFile, reason: str) -> None:
        self._rejections.append(Rejection(file.path, reason))

    def _examine(self, file: IndexedFile) -> None:
        """Decide whether one file is the next geometry or a rejection: by its name, then by
        what it becomes (read from the cache when it is there, else loaded), in the order the
        checks always ran: load, same shape as an earlier geometry, convex parts."""
        if file.rejection is not None:
            return self._reject(file, file.rejection)
        if file.geometry_id in self._ids:
            return self._reject(file, f"{file.name}: duplicate geometry id {file.geometry_id!r} "
                                      f"(also {self._ids[file.geometry_id]})")
        digest = self._digest(file)
        meta = self._cache.meta(digest, file) if self._cache and digest else None
        done = None
        if meta is not None:  # what the file became, without reading its mesh
            load_error, parts_error = meta["load_error"], meta["parts_error"]
            key = tuple(meta["key"]) if meta["key"] is not None else None
            decomposed = meta["parts"] is not None or parts_error is not None
        else:
            done = self._load(file)
            load_error, parts_error, key, decomposed = done.load_error, None, done.key, False
        if load_error is not None or key in self._shapes:
            if done is not None:
                self._write(file, digest, done)
            if load_error is not None:
                return self._reject(file, load_error)
            return self._reject(file, f"{file.name}: the same shape as {self._shapes[key]} "
                                      "(one mesh saved twice)")
        if not decomposed:
            done = self._decompose(file, done or self._read(file, digest) or self._load(file))
            self._write(file, digest, done)
            if done.load_error is not None:  # the file changed between two reads
                return self._reject(file, done.load_error)
            parts_error = done.parts_error
        if parts_error is not None:
            return self._reject(file, parts_error)
        self._ids[file.geometry_id] = file.name
        self._shapes[key] = file.name
        self._usable.append((file, digest))
        if done is not None:
            self._loaded[len(self._usable) - 1] = self._geometry(file, done)


def load_mesh_dir(path: str | Path, cache: str | Path | None = None) -> tuple[list[Geometry], list[Rejection]]:
    """Load every usable object of a mesh collection (the folder and all folders below it).

    Returns the geometries in the order of their relative paths and one `Rejection` per file
    (or unreadable folder) that did not become a geometry, with the reason. `MeshCollection`
    loads only as many as are needed; `cache` as there.
    """
    collection = MeshCollection(path, cache)
    geometries = collection.geometries()
    return geometries, collection.rejections()
