"""Georeferenced rasters: GeoTIFF (any raster GDAL reads) as a source of map windows, and
GeoTIFF writing.

A :class:`RasterSource` opens a raster with rasterio and hands out row windows of one band
(:meth:`RasterSource.read_rows`), so a map is parsed strip by strip and never held whole in
memory (:func:`roadgraph.maps.parse_map` with a source or a ``.tif`` path). Its ``crs`` and
``transform`` come from the file; ``transform`` is in the graph convention of
:mod:`roadgraph.graphio` (graph pixels, centres at integers -> CRS coordinates: the file's
geotransform shifted by half a pixel).

Values: a float band is a road probability map in [0, 1]; an integer band is a mask (road =
nonzero) when it holds one nonzero value, else a probability map (``v / 255`` for 8 bit,
``v / 65535`` for 16 bit), decided by one pass over the band (skipped for a 1-bit band) unless
``soft`` says. The band's nodata value counts as background. The same rules as
:func:`roadgraph.data.io.read_input` for PNG / TIFF files read whole.

A :class:`NpySource` does the same for a ``.npy`` file (memory-mapped).

Both pickle as their path and settings (a Dask worker reopens the file).

Examples
--------
>>> from roadgraph.geo import open_raster                     # doctest: +SKIP
>>> src = open_raster("district.tif")                          # doctest: +SKIP
>>> src.width, src.height, src.crs, src.soft                   # doctest: +SKIP
(32768, 32768, 'EPSG:32635', False)
>>> strip = src.read_rows(0, 128)     # (128, 32768) uint8 0/1  # doctest: +SKIP
"""

from __future__ import annotations

import math
import os
import warnings
from typing import Any

import numpy as np

from ._fs import atomic_write
from .graphio import graph_transform_of_raster, raster_transform_of_graph

__all__ = ["GeoError", "RasterSource", "NpySource", "open_raster", "write_geotiff", "GEOTIFF_EXTENSIONS"]

GEOTIFF_EXTENSIONS = (".tif", ".tiff", ".gtiff", ".vrt", ".jp2", ".img")

#: Decoded-block cache of GDAL (bytes; set through ``GDAL_CACHEMAX`` unless the environment
#: sets it): a few strips of a wide map.
GDAL_CACHE_BYTES = 256 << 20


class GeoError(ValueError):
    """A raster that cannot be used as asked; the message starts with the path."""


def _rasterio() -> Any:
    try:
        import rasterio  # optional: rasterio
    except ImportError:  # pragma: no cover - depends on the environment
        raise ImportError("reading GeoTIFF needs rasterio: pip install 'roadgraph[geo]'") from None
    return rasterio


def _crs_str(crs: Any) -> str | None:
    if crs is None:
        return None
    epsg = crs.to_epsg()
    return f"EPSG:{epsg}" if epsg else crs.to_wkt()


def _is_identity(t: Any) -> bool:
    return tuple(t)[:6] == (1.0, 0.0, 0.0, 0.0, 1.0, 0.0)


class _WindowSource:
    """Common part of the sources: size, value kind, row windows as mask or probabilities."""

    path: str
    width: int
    height: int
    soft: bool | None
    crs: str | None = None
    transform: tuple[float, float, float, float, float, float] | None = None
    _scale: float = 1.0  # integer probability maps: 1 / dtype max

    def _raw_rows(self, y0: int, y1: int) -> np.ndarray:  # pragma: no cover - abstract
        raise NotImplementedError

    def _nodata_zero(self, a: np.ndarray) -> np.ndarray:
        return a

    def read_rows(self, y0: int, y1: int) -> np.ndarray:
        """Rows ``y0 .. y1 - 1`` (whole width): ``(y1 - y0, width)`` uint8 0/1 for a mask,
        float32 in [0, 1] for a probability map. While ``soft`` is undecided (None: an
        integer band) the rows are read as a mask and their nonzero values noted
        (:attr:`values_seen`).

        Raises GeoError on NaN or values outside [0, 1] in a float band."""
        y0, y1 = max(0, int(y0)), min(self.height, int(y1))
        a = self._nodata_zero(self._raw_rows(y0, y1))
        if not self.soft:
            if a.dtype.kind == "f":
                return (a >= 0.5).view(np.uint8)
            if self._bits01 and a.dtype == np.uint8:
                return a  # a 1-bit band: 0/1 already
            nz = a != 0
            if self.soft is None and a.size:
                self._note_values(a, nz)
            return nz.view(np.uint8)  # bool -> 0/1 bytes, no copy
        if a.dtype.kind == "f":
            p = a.astype(np.float32, copy=False)
            if not np.isfinite(p).all():
                raise GeoError(f"{self.path}: NaN or infinite values in rows {y0}..{y1 - 1} of a probability map")
            if p.size and (p.min() < 0.0 or p.max() > 1.0):
                raise GeoError(
                    f"{self.path}: probabilities must be in [0, 1], found values in "
                    f"[{float(p.min()):g}, {float(p.max()):g}] in rows {y0}..{y1 - 1}"
                )
            return np.ascontiguousarray(p)
        if a.dtype.kind == "i" and a.size and int(a.min()) < 0:
            raise GeoError(f"{self.path}: negative values in rows {y0}..{y1 - 1} of an integer probability map")
        return a.astype(np.float32) * np.float32(self._scale)

    #: ``(v, multi)`` of the rows read while ``soft`` was undecided: their one nonzero value
    #: (0: none yet), and whether they held more than one (a probability map).
    values_seen: tuple[int, bool] = (0, False)

    _bits01 = False  # values are 0/1 by the file's type (a 1-bit band)

    def _note_values(self, a: np.ndarray, nz: np.ndarray) -> None:
        mx = int(a.max())
        if mx == 0:
            return
        v, multi = self.values_seen
        if not multi:
            # one nonzero value: every nonzero pixel equals the maximum (free when it is 1)
            multi = (v != 0 and mx != v) or (
                (mx != 1 or a.dtype.kind == "i") and np.count_nonzero(nz) != np.count_nonzero(a == mx)
            )
        self.values_seen = (v or mx, bool(multi))

    def _decide_soft(self, soft: bool | None, dtype: np.dtype, nbits: int | None) -> bool | None:
        """True / False when the file's type decides (or ``soft`` says); None for an integer
        band, decided while it is read (:attr:`values_seen`)."""
        if soft is not None:
            return bool(soft)
        if dtype.kind == "f":
            return True
        if dtype == np.bool_ or nbits == 1:
            return False
        return None

    def spec(self) -> dict:
        """What a worker needs to reopen this source."""
        raise NotImplementedError  # pragma: no cover

    def close(self) -> None:
        """Release the file (a closed source cannot be read)."""

    def __getstate__(self) -> dict:
        return self.spec()


class RasterSource(_WindowSource):
    """One band of a raster file read by windows with rasterio (see the module docs).

    Parameters
    ----------
    path : path-like
        A GeoTIFF (or any raster GDAL reads).
    band : int, optional
        1-based band; required when the file has more than one.
    soft : bool or None
        Probability map (True), mask (False), or decide by the values (None).
    require_crs : bool
        Refuse a file without a CRS or geotransform (GeoError); ``False`` falls back to pixel
        coordinates (``crs`` / ``transform`` None).
    """

    def __init__(
        self, path: str | os.PathLike, band: int | None = None, soft: bool | None = None, require_crs: bool = True
    ) -> None:
        rio = _rasterio()
        self.path = os.fspath(path)
        self._band_arg, self._require_crs = band, bool(require_crs)
        if not os.path.exists(self.path):
            raise FileNotFoundError(f"{self.path}: no such map file")
        if os.path.isdir(self.path):
            raise GeoError(f"{self.path}: is a folder, not a raster")
        # GDAL sizes its block cache once, from this (a share of the RAM otherwise); compressed
        # blocks of a window are decoded on all cores
        os.environ.setdefault("GDAL_CACHEMAX", str(GDAL_CACHE_BYTES >> 20))
        os.environ.setdefault("GDAL_NUM_THREADS", "ALL_CPUS")
        try:
            with warnings.catch_warnings():  # a file without georeferencing is reported below, once
                warnings.simplefilter("ignore", rio.errors.NotGeoreferencedWarning)
                self._ds = rio.open(self.path)
        except rio.errors.RasterioIOError as e:
            msg = str(e).replace(self.path + ": ", "").splitlines()[0] if str(e) else "cannot open"
            raise GeoError(f"{self.path}: not a raster GDAL can read ({msg})") from None
        ds = self._ds
        try:
            if ds.count > 1 and band is None:
                raise GeoError(f"{self.path}: has {ds.count} bands; choose the road band with --band N (1..{ds.count})")
            b = 1 if band is None else int(band)
            if not 1 <= b <= ds.count:
                raise GeoError(f"{self.path}: --band {band} out of range (the file has {ds.count} band(s), 1-based)")
            self.band = b
            self.width, self.height = int(ds.width), int(ds.height)
            if self.width < 1 or self.height < 1:
                raise GeoError(f"{self.path}: empty raster ({self.width} x {self.height})")
            try:
                self.dtype = np.dtype(ds.dtypes[b - 1])
            except TypeError:  # GDAL types numpy has no dtype for (complex_int16, ...)
                raise GeoError(f"{self.path}: band {b} has type {ds.dtypes[b - 1]}, expected integers or floats") from None
            if self.dtype.kind not in "uifb":
                raise GeoError(f"{self.path}: band {b} has type {self.dtype}, expected integers or floats")
            self.nodata = ds.nodatavals[b - 1]
            georef = ds.crs is not None and not _is_identity(ds.transform)
            if not georef and self._require_crs:
                what = "no coordinate reference system (CRS)" if ds.crs is None else "no geotransform"
                raise GeoError(f"{self.path}: has {what}; pass --pixels to parse it in pixel coordinates only")
            self.crs = _crs_str(ds.crs) if georef else None
            self.transform = graph_transform_of_raster(ds.transform) if georef else None
            nb = ds.tags(b, ns="IMAGE_STRUCTURE").get("NBITS")
            self._scale = 1.0 / float(np.iinfo(self.dtype).max) if self.dtype.kind in "ui" else 1.0
            self.soft = self._decide_soft(soft, self.dtype, int(nb) if nb else None)
            self._bits01 = nb == "1" and self.nodata is None
            if self.soft and self.dtype.kind == "i":
                self._scale = 1.0 / float(np.iinfo(self.dtype).max)
        except BaseException:
            self.close()
            raise

    def _raw_rows(self, y0: int, y1: int) -> np.ndarray:
        from rasterio.windows import Window  # optional: rasterio

        try:
            return self._ds.read(self.band, window=Window(0, y0, self.width, y1 - y0))
        except Exception as e:  # noqa: BLE001 - rasterio raises RasterioIOError / CPLE_* on corrupt blocks
            raise GeoError(f"{self.path}: cannot read rows {y0}..{y1 - 1} ({str(e).splitlines()[0] if str(e) else e})") from None

    def _nodata_zero(self, a: np.ndarray) -> np.ndarray:
        nd = self.nodata
        if nd is None or (isinstance(nd, float) and math.isnan(nd) and a.dtype.kind != "f"):
            return a
        if isinstance(nd, float) and math.isnan(nd):
            bad = np.isnan(a)
        else:
            bad = a == np.asarray(nd).astype(a.dtype)
        if bad.any():
            a = a.copy()
            a[bad] = 0
        return a

    def spec(self) -> dict:
        return {"kind": "raster", "path": self.path, "band": self._band_arg, "soft": self.soft, "require_crs": self._require_crs}

    def __setstate__(self, s: dict) -> None:
        self.__init__(s["path"], s["band"], s["soft"], s["require_crs"])  # type: ignore[misc]

    def close(self) -> None:
        ds = getattr(self, "_ds", None)
        if ds is not None:
            ds.close()
            self._ds = None

    def __enter__(self) -> RasterSource:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()

    def __del__(self) -> None:  # pragma: no cover - interpreter shutdown order
        try:
            self.close()
        except Exception:  # noqa: BLE001 - never raise from __del__
            pass

    def __repr__(self) -> str:
        return (
            f"RasterSource({self.path!r}, {self.width} x {self.height}, band {self.band}, {self.dtype}, "
            f"{'probabilities' if self.soft else 'mask'}, crs={self.crs!r})"
        )


class NpySource(_WindowSource):
    """A 2-D ``.npy`` map read by windows through a memory map (no CRS)."""

    def __init__(self, path: str | os.PathLike, soft: bool | None = None) -> None:
        self.path = os.fspath(path)
        if not os.path.isfile(self.path):
            raise FileNotFoundError(f"{self.path}: no such map file")
        try:
            self._a = np.load(self.path, mmap_mode="r", allow_pickle=False)
        except (ValueError, OSError) as e:
            raise GeoError(f"{self.path}: not a .npy array ({e})") from None
        if self._a.ndim != 2 or self._a.size == 0:
            raise GeoError(f"{self.path}: expected a non-empty 2-D array, got shape {self._a.shape}")
        if self._a.dtype.kind not in "uifb":
            raise GeoError(f"{self.path}: dtype {self._a.dtype}, expected integers, floats or bool")
        self.height, self.width = (int(v) for v in self._a.shape)
        self.dtype = self._a.dtype
        self._scale = 1.0 / float(np.iinfo(self.dtype).max) if self.dtype.kind in "ui" else 1.0
        self.soft = self._decide_soft(soft, self.dtype, None)

    def _raw_rows(self, y0: int, y1: int) -> np.ndarray:
        return np.asarray(self._a[y0:y1])

    def spec(self) -> dict:
        return {"kind": "npy", "path": self.path, "soft": self.soft}

    def __setstate__(self, s: dict) -> None:
        self.__init__(s["path"], s["soft"])  # type: ignore[misc]

    def close(self) -> None:
        self._a = None


def open_raster(
    path: str | os.PathLike, band: int | None = None, soft: bool | None = None, require_crs: bool = True
) -> _WindowSource:
    """A window source for ``path``: :class:`NpySource` for ``.npy``, else :class:`RasterSource`."""
    p = os.fspath(path)
    if p.lower().endswith(".npy"):
        if band not in (None, 1):
            raise GeoError(f"{p}: a .npy map has one band, got --band {band}")
        return NpySource(p, soft)
    return RasterSource(p, band, soft, require_crs)


def write_geotiff(
    path: str | os.PathLike,
    image: np.ndarray,
    transform: Any,
    crs: str | None,
    *,
    nbits: int | None = None,
    compress: str = "deflate",
    tiled: bool = True,
    tags: dict | None = None,
) -> None:
    """Write a 2-D ``image`` as a single-band GeoTIFF, atomically (temporary file + rename).

    ``transform`` is in the graph convention (:mod:`roadgraph.graphio`; the file gets the
    pixel-corner geotransform); ``nbits=1`` stores a 0/1 (or 0/255, stored as 0/1) mask in one
    bit per pixel."""
    rio = _rasterio()
    from affine import Affine  # optional: affine

    img = np.asarray(image)
    if img.ndim != 2 or img.size == 0:
        raise ValueError(f"image: expected a non-empty 2-D array, got shape {img.shape}")
    if nbits == 1:
        img = (img != 0).astype(np.uint8)
    aff = Affine(*raster_transform_of_graph(transform)) if transform is not None else Affine.identity()
    h, w = img.shape
    profile: dict[str, Any] = {
        "driver": "GTiff",
        "width": w,
        "height": h,
        "count": 1,
        "dtype": img.dtype.name,
        "crs": crs,
        "transform": aff,
        "compress": compress,
    }
    if tiled and w >= 256 and h >= 256:
        profile.update(tiled=True, blockxsize=256, blockysize=256)
    if nbits:
        profile["nbits"] = int(nbits)
    if w * h > (3 << 30):
        profile["BIGTIFF"] = "YES"

    def write(tmp: str) -> None:
        os.environ.setdefault("GDAL_CACHEMAX", str(GDAL_CACHE_BYTES >> 20))
        with rio.open(tmp, "w", **profile) as dst:
            rows = max(256, (64 << 20) // max(1, w * img.dtype.itemsize))
            from rasterio.windows import Window  # optional: rasterio

            for y in range(0, h, rows):
                y1 = min(h, y + rows)
                dst.write(img[y:y1], 1, window=Window(0, y, w, y1 - y))
            if tags:
                dst.update_tags(**{k: str(v) for k, v in tags.items()})

    atomic_write(path, write)
