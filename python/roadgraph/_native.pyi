"""Type stubs for the compiled extension ``roadgraph._native`` (rust/roadgraph-py).

Array arguments must already have the stated dtype (the extension does not cast: a wrong
dtype is a ``TypeError``); 2-D/3-D image inputs must be C-contiguous. Coordinates are pixels
(x right, y down). A "packed batch" of B graphs is ``nodes`` (M, 2) float32 stacked,
``node_offsets`` (B + 1,) int64, ``edges`` (K, 2) int64 with graph-local indices stacked,
``edge_offsets`` (B + 1,) int64 (one tuple argument going in, :data:`_Packed`). Bad input
raises ``ValueError``; I/O failures ``OSError``.

Defaults live in the Rust core only: every parameter struct is exported as
``<concept>_defaults()`` (a dict ``field -> number``, the facade's dataclass defaults), and
every call takes ``params``, a dict overriding single fields of those defaults (``None``:
the defaults; an unknown name is a ``ValueError`` naming it). The topology tables come as
``topology_tables()``.

Keep in sync with the Rust signatures: tests/test_stubs.py checks names and parameters.
"""

import os
from typing import Any, TypedDict, final

import numpy as np
from numpy.typing import NDArray

__all__ = [
    "__version__",
    "draw_graph",
    "synth_defaults",
    "synth_generate_into",
    "synth_max_nodes",
    "thin",
    "thin_batch",
    "normalize_width",
    "normalize_width_batch",
    "clean_defaults",
    "hysteresis_batch",
    "clean_batch",
    "clean_window",
    "clean_window_overlap",
    "corrupt_defaults",
    "corrupt_ranges",
    "corrupt_batch",
    "upsample_batch",
    "label_components_batch",
    "classic_defaults",
    "graph_from_skeleton_batch",
    "road_width_batch",
    "road_widths",
    "parse_classic_batch",
    "topology_batch",
    "topology_tables",
    "simplify_graph_batch",
    "planarize_graph_batch",
    "merge_defaults",
    "tile_origins",
    "extract_tiles",
    "merge_tiles",
    "classic_piece",
    "classic_required_overlap",
    "parse_classic_pieces",
    "parse_classic_strips",
    "OsmNetwork",
    "osm_read",
    "osm_read_bytes",
    "osm_project",
    "osm_patch_defaults",
    "osm_raster_defaults",
    "OSM_CLASSES",
]

_Packed = tuple[NDArray[np.float32], NDArray[np.int64], NDArray[np.int64], NDArray[np.int64]]
"""A packed batch of graphs: ``(nodes, node_offsets, edges, edge_offsets)``."""

_Params = dict[str, float] | None
"""Overrides of single fields of a ``*_defaults()`` dict (``None``: the core's defaults)."""

__version__: str
"""Version of the roadgraph-py crate the extension was built from."""

OSM_CLASSES: list[str]
"""Drivable OSM ``highway=`` classes, most important first; ``OsmNetwork.edges`` indexes it."""

# --- raster.rs ---------------------------------------------------------------------------

def draw_graph(
    nodes: NDArray[np.float32],
    edges: NDArray[np.int64],
    width: int,
    height: int,
    line_width: float,
) -> NDArray[np.uint8]:
    """Rasterise nodes (N, 2) float32 + edges (E, 2) int64 into a new (height, width) uint8 0/1 image."""

# --- thin.rs -----------------------------------------------------------------------------

def thin(image: NDArray[np.uint8]) -> NDArray[np.uint8]:
    """Thin one (h, w) uint8 mask (nonzero = road) to a 1-px 8-connected skeleton, (h, w) uint8 0/1."""

def thin_batch(images: NDArray[np.uint8]) -> NDArray[np.uint8]:
    """Thin a batch (n, h, w) uint8 of masks in parallel; returns (n, h, w) uint8 0/1."""

def normalize_width(image: NDArray[np.uint8], width: float) -> NDArray[np.uint8]:
    """Thin one (h, w) uint8 mask, then redraw it at line width ``width`` px; (h, w) uint8 0/1."""

def label_components_batch(images: NDArray[np.uint8]) -> tuple[NDArray[np.int32], NDArray[np.int64]]:
    """8-connected road regions of a batch (n, h, w) uint8: labels (n, h, w) int32 (0 = background,
    1..count in raster order of each region's first pixel) and counts (n,) int64."""

def normalize_width_batch(images: NDArray[np.uint8], width: float) -> NDArray[np.uint8]:
    """Thin a batch (n, h, w) uint8, then redraw each at line width ``width`` px; (n, h, w) uint8 0/1."""

# --- clean.rs ----------------------------------------------------------------------------

def clean_defaults() -> dict[str, float]:
    """The core's default cleaning parameters (``CleanParams::default()``), by field name."""

def hysteresis_batch(
    images: NDArray[np.float32] | NDArray[np.uint8], high: float, low: float, grey: bool = True
) -> NDArray[np.uint8]:
    """Hysteresis of a batch (n, h, w): float32 probabilities in [0, 1], or uint8 grey levels
    (``grey=True``: ``v / 255``) or masks (``grey=False``: nonzero = road); (n, h, w) uint8 0/1."""

def clean_batch(
    images: NDArray[np.float32] | NDArray[np.uint8],
    grey: bool = True,
    params: dict[str, float] | None = None,
    classic: dict[str, float] | None = None,
) -> NDArray[np.uint8]:
    """Clean a batch (n, h, w) (inputs as in ``hysteresis_batch``) with the core's cleaning stage;
    ``params`` overrides fields of ``clean_defaults()``, ``classic`` those of ``classic_defaults()``
    (the classic parser's rules the cleaning reads road ends and roads with); (n, h, w) uint8 0/1."""

def clean_window(
    images: NDArray[np.float32] | NDArray[np.uint8],
    road_width: float,
    open: tuple[bool, bool, bool, bool],
    grey: bool = True,
    params: dict[str, float] | None = None,
    classic: dict[str, float] | None = None,
) -> tuple[NDArray[np.uint8], int]:
    """Clean one window (1, h, w) of a map with the map's road width (px) and ``open`` =
    (top, bottom, left, right) its inner edges (``classic`` as in ``clean_batch``); (1, h, w)
    uint8 0/1 and the exact overlap (px)."""

def clean_window_overlap(road_width: float, params: dict[str, float] | None = None) -> int:
    """The overlap (px) that makes cleaning windows exact for ``params`` and ``road_width``."""

# --- corrupt.rs --------------------------------------------------------------------------

def corrupt_defaults() -> dict[str, float]:
    """The core's default corruption parameters (``CorruptParams::NONE``: no corruption), by field name."""

def corrupt_ranges() -> list[tuple[str, float, float]]:
    """``(name, min, max)`` of every corruption parameter (the core's ``RANGES``), in field order."""

def corrupt_batch(masks: NDArray[np.uint8], params: _Params, seed: int, offset: int, ego: bool, soft: bool = False) -> Any:
    """Corrupt a C-contiguous batch (n, h, w) uint8 (nonzero = road) with ``params`` over
    ``corrupt_defaults()``; image ``k`` is image ``offset + k`` of ``seed``; (n, h, w) uint8 0/1,
    or with ``soft`` the probability map, (n, h, w) float32 in [0, 1] (``>= 0.5`` is the binary output)."""

def upsample_batch(probs: NDArray[np.float32], scale: int, blur: float) -> NDArray[np.float32]:
    """Resize a C-contiguous batch (n, h, w) of float32 probabilities in [0, 1] by an integer
    ``scale`` (1 to 8): (n, scale h, scale w) float32, bilinear then a Gaussian of ``blur``
    output px."""

# --- synth.rs ----------------------------------------------------------------------------

def synth_defaults() -> dict[str, float]:
    """The core's default generator parameters (``SynthParams::default()``: the paper's); ``size``,
    ``extra_exits`` and ``zigzag`` are ints."""

def synth_generate_into(
    images: NDArray[np.uint8],
    nodes: NDArray[np.float32],
    adjacency: NDArray[np.bool_],
    num_nodes: NDArray[np.int64],
    seed: int,
    offset: int,
    params: _Params = None,
    fresh: bool = False,
) -> None:
    """Fill writable C-contiguous images (n, S, S) uint8, nodes (n, K, 2) float32, adjacency (n, K, K) bool, num_nodes (n,) int64 in place."""

def synth_max_nodes(params: _Params = None) -> int:
    """``K``, the padded node count of ``synth_generate_into`` for these parameters (all checked first)."""

# --- parse.rs ----------------------------------------------------------------------------

def classic_defaults() -> dict[str, float]:
    """The core's default classic parser parameters (``ClassicParams::default()``), by field name."""

def graph_from_skeleton_batch(
    skeletons: NDArray[np.uint8],
    road_widths: NDArray[np.float32],
    masks: NDArray[np.uint8] | None = None,
    params: _Params = None,
) -> _Packed:
    """Graphs of thinned skeletons (B, H, W) uint8 with road widths (B,) float32 (masks (B, H, W) uint8 optional), ``params`` over ``classic_defaults()``; packed."""

def road_widths(masks: NDArray[np.uint8]) -> NDArray[np.float32]:
    """Road width (px) of each mask (B, H, W) uint8, thinned and measured along the skeleton's links (the domain stage's estimate); (B,) float32, 0 without road."""

def road_width_batch(skeletons: NDArray[np.uint8], masks: NDArray[np.uint8]) -> NDArray[np.float32]:
    """Road width estimate (px) of the classic parser per mask (B, H, W) uint8 and its skeleton (B, H, W) uint8; (B,) float32."""

def parse_classic_batch(
    masks: NDArray[np.uint8] | NDArray[np.float32],
    params: _Params = None,
    clean: _Params = None,
    grey: bool = False,
) -> _Packed:
    """Classic parser (``params`` over ``classic_defaults()``) on road masks (B, H, W) uint8
    (nonzero = road; ``grey=True``: grey levels ``v / 255``) or float32 probabilities; with
    ``clean`` (cleaning parameters over ``clean_defaults()``) each image is cleaned first,
    probabilities are thresholded by hysteresis either way; packed."""

# --- topology.rs -------------------------------------------------------------------------

def topology_batch(graphs: _Packed, sizes: NDArray[np.int64], band: float) -> tuple[NDArray[np.uint8], NDArray[np.int64]]:
    """Labels (B,) uint8 0..=8 and ego node indices (B,) int64 (-1 for label 8) of a packed batch with sizes (B, 2) int64 (width, height)."""

class _TopologyTables(TypedDict):
    band: float
    other: int
    num_classes: int
    exits: list[tuple[bool, bool, bool] | None]
    minimal_nodes: list[int]

def topology_tables() -> _TopologyTables:
    """The core's tables: default border ``band``, the ``other`` label, ``num_classes``, per label
    its ``exits`` ``(left, front, right)`` (``None`` for ``other``) and ``minimal_nodes``."""

# --- graph.rs ----------------------------------------------------------------------------

def simplify_graph_batch(graphs: _Packed, sizes: NDArray[np.int64], tol: float) -> _Packed:
    """The packed batch with each graph's redundant degree-2 nodes removed (Douglas-Peucker of every chain at ``tol`` px)."""

def planarize_graph_batch(graphs: _Packed, sizes: NDArray[np.int64]) -> _Packed:
    """The packed batch with every proper crossing of two edges made a node of both."""

# --- tiles.rs ----------------------------------------------------------------------------

def tile_origins(width: int, height: int, tile: int, overlap: int) -> NDArray[np.int64]:
    """Tile origins (T, 2) int64 ``(x0, y0)``, row-major, covering a ``width`` x ``height`` map."""

def extract_tiles(map: NDArray[np.uint8], origins: NDArray[np.int64], tile: int) -> NDArray[np.uint8]:
    """Tiles (T, tile, tile) uint8 0/1 cut from a C-contiguous (h, w) uint8 map at origins (T, 2) int64."""

def merge_defaults() -> dict[str, float]:
    """The core's default merge parameters (``MergeParams::default()``, pixels), by field name."""

def merge_tiles(
    graphs: _Packed,
    origins: NDArray[np.int64],
    width: int,
    height: int,
    tile: int,
    overlap: int,
    params: _Params = None,
) -> tuple[NDArray[np.float32], NDArray[np.int64]]:
    """Merge packed tile graphs (tile coords, origins (T, 2) int64; ``params`` over ``merge_defaults()``) into one map graph: nodes (M, 2) float32, edges (K, 2) int64."""

# --- osm.rs ------------------------------------------------------------------------------

class _PatchMeta(TypedDict):
    labels: NDArray[np.uint8]
    ego: NDArray[np.float64]
    widths: NDArray[np.float32]
    tries: NDArray[np.uint32]
    rejected: dict[str, int]
    """Counts of ``accepted`` and of the rejected candidates by reason: ``crossing``, ``touching``, ``no_ego``, ``short``, ``outside``."""

class _PatchBatch(_PatchMeta):
    images: NDArray[np.uint8]
    nodes: NDArray[np.float32]
    node_offsets: NDArray[np.int64]
    edges: NDArray[np.int64]
    edge_offsets: NDArray[np.int64]

class _Region(TypedDict):
    image: NDArray[np.uint8]
    nodes: NDArray[np.float32]
    edges: NDArray[np.int64]
    mpp: float
    x0_m: float
    y0_m: float
    lat0: float
    lon0: float

@final
class OsmNetwork:
    """A drivable road network read from OpenStreetMap, in local metres (made by ``osm_read``; no constructor)."""

    @property
    def num_nodes(self) -> int:
        """Number of network nodes."""
    @property
    def num_edges(self) -> int:
        """Number of network edges."""
    @property
    def num_ways(self) -> int:
        """Number of OSM ways kept."""
    @property
    def total_length_m(self) -> float:
        """Total drivable length, metres."""
    @property
    def origin(self) -> tuple[float, float]:
        """Projection centre ``(lat0, lon0)`` in degrees."""
    @property
    def bounds_m(self) -> tuple[float, float, float, float]:
        """``(x0, y0, x1, y1)`` metres."""
    def nodes_m(self) -> NDArray[np.float64]:
        """Node positions (N, 2) float64, metres (x east, y north)."""
    def osm_ids(self) -> NDArray[np.int64]:
        """Node OSM ids (N,) int64."""
    def edges(self) -> tuple[NDArray[np.int64], NDArray[np.uint8]]:
        """Edges (E, 2) int64 and their road class index (E,) uint8 into ``OSM_CLASSES``."""
    def to_latlon(self, xy: NDArray[np.float64]) -> NDArray[np.float64]:
        """Local metres (N, 2) float64 -> (lat, lon) degrees (N, 2) float64."""
    def patches(self, count: int, seed: int = 0, first: int = 0, params: dict[str, Any] | None = None) -> _PatchBatch:
        """Ego patches ``first .. first + count`` (``params`` over ``osm_patch_defaults()``): images (N, S, S) uint8 0/1, packed graphs (pixels), labels (N,) uint8, ego (N, 3) float64 lat/lon/heading, widths (N,) float32, tries (N,) uint32, rejected counts."""
    def export_chunk(
        self, dir: str | os.PathLike[str], names: list[str], seed: int = 0, first: int = 0, params: dict[str, Any] | None = None
    ) -> _PatchMeta:
        """Write patch ``first + i`` (``params`` as in ``patches``) as ``dir/{names[i]}.png``/``.json``; returns their metadata (as ``patches``, less images and graphs)."""
    def rasterize(self, params: dict[str, Any] | None = None) -> _Region:
        """The whole region: image (H, W) uint8 0/1, nodes (M, 2) float32, edges (K, 2) int64; east = x0_m + x * mpp, north = y0_m - y * mpp."""

def osm_patch_defaults() -> dict[str, Any]:
    """The core's default patch settings (``PatchConfig::default()``) by keyword: numbers, bools, ``lane_offset_m`` a (lo, hi) tuple."""

def osm_raster_defaults() -> dict[str, Any]:
    """The core's default region raster settings (``RegionConfig::default()``) by keyword."""

def osm_read(path: str | os.PathLike[str], minor_service: bool = False) -> OsmNetwork:
    """Read the drivable roads of an ``.osm.pbf`` file."""

def osm_read_bytes(data: bytes | bytearray, minor_service: bool = False) -> OsmNetwork:
    """``osm_read`` on the bytes of a PBF file."""

def osm_project(lat0: float, lon0: float, latlon: NDArray[np.float64]) -> NDArray[np.float64]:
    """(lat, lon) degrees (N, 2) float64 -> local metres (x east, y north) (N, 2) float64 of a projection centred at (lat0, lon0)."""

# --- the classic parse of a map by pieces (mapparse.rs; roadgraph._mapparse)
def classic_piece(
    window: NDArray[np.uint8],
    window_rect: tuple[int, int, int, int],
    core: tuple[int, int, int, int],
    map_size: tuple[int, int],
) -> dict[str, Any]:
    """The skeleton piece of ``core`` (x0, y0, x1, y1) from the map window (h, w) uint8 covering
    ``window_rect`` of a ``map_size`` (width, height) map: ``core``, ``pixels`` int64 (map
    indices, ascending), ``area``, ``iterations``, ``overlap`` (-1: none), border lines
    ``top`` / ``bottom`` / ``left`` / ``right`` uint8."""

def parse_classic_pieces(pieces: list[dict[str, Any]], map_size: tuple[int, int], params: _Params = None) -> _Packed:
    """The classic parse of a map from its pieces (``classic_piece``); packed, one graph."""

def parse_classic_strips(mask: NDArray[np.uint8], rows: int | None = None, params: _Params = None) -> _Packed:
    """The classic parse of a whole mask (h, w) uint8 by strips of ``rows`` core rows (``None``: the
    core's ``STRIP_ROWS``); packed, one graph."""

def classic_required_overlap(iterations: int) -> int:
    """Overlap (px) every piece needs for a largest thinning iteration count ``iterations``."""
