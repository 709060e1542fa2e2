"""Write OSM ego patches to a dataset folder (the layout of the real data).

``DIR/NAME.png`` (128 x 128, 0/255), ``DIR/NAME.json`` (the ground-truth graph,
:meth:`roadgraph.Graph.to_dict`), ``DIR/labels.csv`` (``file,label,left,front,right``, as in
the Argoverse labels), ``DIR/meta.csv`` (ego latitude, longitude, heading, drawn width) and
``DIR/ATTRIBUTION`` (ODbL: the files are derived from OpenStreetMap).

Nothing is half-written: everything goes to a hidden temporary folder next to ``DIR`` that is
renamed into place at the end.
"""

from __future__ import annotations

import os
import shutil
import tempfile
import time
from dataclasses import dataclass, field
from typing import Any, Callable

import cv2
import numpy as np

from .._pictures import tile_grid
from ..osm import ATTRIBUTION, RoadNetwork, label_exits, read

__all__ = ["ExportSummary", "export_patches", "atomic_folder", "LABEL_NAMES"]

LABEL_NAMES = {
    0: "none",
    1: "right",
    2: "front",
    3: "front+right",
    4: "left",
    5: "left+right",
    6: "left+front",
    7: "left+front+right",
    8: "other",
}


@dataclass
class ExportSummary:
    out_dir: str
    count: int
    label_counts: dict = field(default_factory=dict)
    rejected: dict = field(default_factory=dict)
    seconds: float = 0.0

    def distribution_table(self) -> str:
        """The label distribution as a small text table."""
        lines = ["label  exits              count   share"]
        for k in range(9):
            c = self.label_counts.get(k, 0)
            if c:
                lines.append(f"{k:>5}  {LABEL_NAMES[k]:<17} {c:>6}  {100.0 * c / max(self.count, 1):5.1f} %")
        return "\n".join(lines)


class atomic_folder:
    """Context manager: a temporary folder next to ``path`` that replaces ``path`` on success
    (an existing ``path`` must be empty unless ``overwrite``) and is removed on failure."""

    def __init__(self, path: str | os.PathLike, overwrite: bool = False) -> None:
        self.path = os.path.abspath(os.fspath(path))
        self.overwrite = overwrite
        self.tmp = ""

    def __enter__(self) -> str:
        p = self.path
        if os.path.exists(p):
            if not os.path.isdir(p):
                raise FileExistsError(f"{p}: exists and is not a folder")
            if os.listdir(p) and not self.overwrite:
                raise FileExistsError(f"{p}: folder exists and is not empty (pass --overwrite)")
        parent = os.path.dirname(p)
        os.makedirs(parent, exist_ok=True)
        self.tmp = tempfile.mkdtemp(prefix=f".{os.path.basename(p)}.tmp", dir=parent)
        return self.tmp

    def __exit__(self, exc_type: Any, exc: Any, tb: Any) -> None:
        if exc_type is not None:
            shutil.rmtree(self.tmp, ignore_errors=True)
            return
        p = self.path
        old = None
        if os.path.exists(p):
            old = tempfile.mkdtemp(prefix=f".{os.path.basename(p)}.old", dir=os.path.dirname(p))
            os.rmdir(old)
            os.rename(p, old)
        try:
            os.rename(self.tmp, p)
        except BaseException:
            if old is not None:
                os.rename(old, p)
            shutil.rmtree(self.tmp, ignore_errors=True)
            raise
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)


def export_patches(
    source: str | os.PathLike | RoadNetwork,
    out_dir: str | os.PathLike,
    count: int,
    seed: int = 0,
    *,
    overwrite: bool = False,
    prefix: str = "osm",
    chunk: int = 4096,
    progress: Callable[[int, int], None] | None = None,
    **patch_kwargs: Any,
) -> ExportSummary:
    """Extract ``count`` patches of ``seed`` from ``source`` (a path or a
    :class:`~roadgraph.osm.RoadNetwork`) and write them to ``out_dir`` (see the module docs).

    ``patch_kwargs`` are the settings of :meth:`RoadNetwork.patches` (``width``,
    ``width_jitter``, ...). Images are 1-bit PNGs (read back as 0/255).
    Patches are made ``chunk`` at a time, so memory stays bounded for any ``count``.

    Raises ValueError (bad count / settings / input file), FileExistsError (non-empty
    ``out_dir`` without ``overwrite``), OSError (cannot write). On any error ``out_dir`` is
    left as it was.
    """
    if int(count) != count or count < 1:
        raise ValueError(f"count: must be a positive integer, got {count!r}")
    if not 0 <= seed < 2**63:
        raise ValueError(f"seed: must be in [0, 2^63), got {seed}")
    if not prefix or os.sep in prefix or prefix.startswith("."):
        raise ValueError(f"prefix: must be a plain file name prefix, got {prefix!r}")
    t0 = time.perf_counter()
    net = source if isinstance(source, RoadNetwork) else read(source)
    counts = np.zeros(9, dtype=np.int64)
    rejected: dict = {}
    digits = max(6, len(str(count - 1)))
    with atomic_folder(out_dir, overwrite) as tmp:
        label_rows = ["file,label,left,front,right"]
        meta_rows = ["file,lat,lon,heading_deg,width_px"]
        done = 0
        while done < count:
            n = min(chunk, count - done)
            # Rust makes the patches and writes NAME.png / NAME.json in parallel (GIL released)
            b = net._export_chunk(tmp, prefix, digits, n, int(seed), done, **patch_kwargs)
            names, labels = b["names"], b["labels"]
            exits = label_exits(labels)
            for i in range(n):
                lab = int(labels[i])
                l_, f_, r_ = (int(v) for v in exits[i])
                label_rows.append(f"{names[i]}.png,{lab},{l_},{f_},{r_}")
                lat, lon, hd = b["ego"][i]
                meta_rows.append(f"{names[i]}.png,{lat:.7f},{lon:.7f},{hd:.2f},{float(b['widths'][i]):.3f}")
            counts += np.bincount(labels.astype(np.int64), minlength=9)[:9]
            for k, v in b["rejected"].items():
                rejected[k] = rejected.get(k, 0) + int(v)
            done += n
            if progress is not None:
                progress(done, count)
        with open(os.path.join(tmp, "labels.csv"), "w") as f:
            f.write("\n".join(label_rows) + "\n")
        with open(os.path.join(tmp, "meta.csv"), "w") as f:
            f.write("\n".join(meta_rows) + "\n")
        with open(os.path.join(tmp, "ATTRIBUTION"), "w") as f:
            src = os.path.basename(getattr(net, "source", "") or "")
            f.write(f"{ATTRIBUTION}\nDerived from {src or 'an OpenStreetMap extract'} by roadgraph osm-patches (seed {seed}).\n")
    return ExportSummary(
        out_dir=os.path.abspath(os.fspath(out_dir)),
        count=int(count),
        label_counts={k: int(v) for k, v in enumerate(counts) if v},
        rejected=rejected,
        seconds=time.perf_counter() - t0,
    )


def patch_sheet(images: Any, graphs: Any = None, labels: Any = None, cols: int = 8, scale: int = 2, gap: int = 4) -> np.ndarray:
    """A contact sheet of masks (BGR uint8) for looking at data: roads white, the ground-truth
    graph (when given) drawn over them in green with red nodes, the label (when given) in the
    corner of each tile."""
    imgs = np.asarray(images)
    n = len(imgs)
    h, w = imgs.shape[1:3]
    th, tw = h * scale, w * scale
    tiles = []
    for i in range(n):
        t = cv2.resize(((imgs[i] > 0) * 255).astype(np.uint8), (tw, th), interpolation=cv2.INTER_NEAREST)
        t = cv2.cvtColor(t, cv2.COLOR_GRAY2BGR)
        if graphs is not None:
            t //= 2
            g = graphs[i]
            pt = lambda p: (int(round((p[0] + 0.5) * scale - 0.5)), int(round((p[1] + 0.5) * scale - 0.5)))  # noqa: E731
            for a, b in g.edges.tolist():
                cv2.line(t, pt(g.nodes[a]), pt(g.nodes[b]), (60, 220, 60), max(1, scale // 2), cv2.LINE_AA)
            for p in g.nodes:
                cv2.circle(t, pt(p), scale + 1, (40, 40, 255), -1, cv2.LINE_AA)
        if labels is not None:
            cv2.putText(
                t,
                str(int(labels[i])),
                (4, 14 * scale // 2 + 4),
                cv2.FONT_HERSHEY_SIMPLEX,
                0.3 * scale,
                (255, 200, 0),
                1,
                cv2.LINE_AA,
            )
        tiles.append(t)
    return tile_grid(tiles, cols, gap=gap, fill=90, tile_shape=(th, tw))
