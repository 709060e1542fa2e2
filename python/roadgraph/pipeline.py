"""One way in: :class:`Parser`, a pipeline of typed stages that parses a layout, a batch or a map.

The stages run in this order; each is a small frozen dataclass, validated when it is made:

1. :class:`Domain` -- measures each input (road width, size, metres per pixel) and maps it into
   the training domain of every learned stage behind it, and the graph back
   (:mod:`roadgraph.domain`); nothing for the classic parser alone, which is invariant.
2. :class:`Clean` -- the rule-based cleaning (:mod:`roadgraph.cleaning`: hysteresis of
   probability maps, specks, holes, gap bridging), in front of every parser.
3. :class:`Restore` -- the learned mask restorer (:mod:`roadgraph.restoration`), off, on, or
   ``"auto"`` (only where the restored mask disagrees with the input).
4. :class:`Parse` -- ``"classic"`` (the Rust skeleton parser) or a network (``"ae"``,
   ``"supervised"``, a checkpoint path).
5. :class:`Check` -- a network's graph checked against the skeleton graph of its own input
   (:mod:`roadgraph.support`).
6. :class:`Simplify` -- Douglas-Peucker of the final polylines (off by default).

The input is validated once (:func:`roadgraph._validate.as_input`), at the door. The same object
parses one image (:meth:`Parser.parse`), a batch (:meth:`Parser.parse_batch`) and a map of any
size by tiles (:meth:`Parser.parse_map`); :func:`roadgraph.parse`, :func:`roadgraph.parse_batch`,
:func:`roadgraph.maps.parse_map` and the CLI are thin wrappers over it.

Named presets (:meth:`Parser.preset`, :data:`PRESETS`):

- ``"fast"``: the classic parser with its cleaning (no network; about 0.1 ms a layout);
- ``"robust"``: the learned restorer where the input needs it (``restore="auto"``), then the
  classic parser: of the presets and of the auto-encoder behind the restorer, the one the
  validation sets show best across clean inputs, noisy inputs and the width and scale sweep
  (``benches/bench_robust.py``, ``benches/bench_domain.py``; ``docs/benchmarks.md``, "Presets");
- ``"paper"``: the self-supervised auto-encoder as the paper publishes it (no cleaning, no
  restorer, no check).

:data:`DEFAULT_PRESET` is what ``rg.parse(x)`` uses.

>>> import numpy as np, roadgraph as rg
>>> m = np.zeros((128, 128), np.uint8); m[:, 60:67] = 1
>>> rg.Parser.preset("fast").parse(m)
Graph(num_nodes=2, num_edges=1, size=128x128)
>>> rg.Parser(method="classic", simplify=2.0).parse_batch(np.stack([m, m.T]))
[Graph(num_nodes=2, num_edges=1, size=128x128), Graph(num_nodes=2, num_edges=1, size=128x128)]
"""

from __future__ import annotations

import dataclasses
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Callable

import cv2
import numpy as np

from ._mapengine import parse_map_resolved
from ._mapparse import STRIP_OPTIONS
from ._params import ClassicParams
from ._tiling import MapOptions, _map_input
from ._validate import as_input, check_float, check_int
from .classic import parse_batch_classic
from .cleaning import CleanParams
from .domain import (
    DomainWarning,
    check_normalize,
    measure_widths,
    out_of_domain,
    redraw_wide_classic,
    rescale,
    to_framed_domain,
    warn_outside,
)
from .graph import LAYOUT_SIZE, Graph, GraphBatch, layout_defects, simplify_batch
from .osm import PATCH_DEFAULTS
from .restoration import AUTO_IOU, AUTO_WHOLE_IOU, agreement, restore, restorer_domain, vet_restoration
from .support import support_layouts

__all__ = [
    "Parser",
    "Domain",
    "Clean",
    "Restore",
    "Parse",
    "Check",
    "Simplify",
    "PRESETS",
    "DEFAULT_PRESET",
    "METHODS",
]

#: Parser methods: the classic parser and the shipped networks (a checkpoint path is a network too).
METHODS = ("classic", "ae", "supervised")

#: The inference settings a network's parse stage takes (fields of
#: :class:`roadgraph.model.config.ModelConfig`; the shipped checkpoints carry calibrated values).
NETWORK_SETTINGS = (
    "node_threshold",
    "adj_threshold",
    "nms_box",
    "max_nodes",
    "prune_collinear",
    "merge_straight",
    "drop_isolated",
    "same_region",
    "region_snap_px",
    "region_close_px",
    "clean_input",
)


def _frozen_mapping(d: Mapping[str, Any] | None, name: str) -> tuple[tuple[str, Any], ...]:
    if d is None:
        return ()
    if not isinstance(d, Mapping):
        raise TypeError(f"{name}: expected a mapping of settings, got {type(d).__name__}")
    return tuple(sorted(d.items()))


@dataclass(frozen=True)
class Domain:
    """The domain stage (:mod:`roadgraph.domain`).

    Parameters
    ----------
    normalize : {"auto", False}
        ``"auto"``: every input outside a learned stage's training domain (road width at the
        model's scale) is mapped into it, and the graph back; ``False``: inputs are left as
        they are, and one outside gets a :class:`roadgraph.domain.DomainWarning`.
    width : float, optional
        The road width of the input in px, when the caller knows it (else it is measured per
        image; a map is measured once).
    metres_per_pixel : float, optional
        The input's ground resolution, when known: an image a network parses whose side covers
        more than :data:`EXTENT_FACTOR` times the networks' layouts (``osm.PATCH_DEFAULTS
        ["extent_m"]``, 40 m: a map, not an ego layout) gets a
        :class:`~roadgraph.domain.DomainWarning` to use :meth:`Parser.parse_map`.
    """

    normalize: Any = "auto"
    width: float | None = None
    metres_per_pixel: float | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "normalize", check_normalize(self.normalize))
        if self.width is not None:
            object.__setattr__(self, "width", check_float(self.width, "width", min=0.5, max=1e4))
        if self.metres_per_pixel is not None:
            object.__setattr__(self, "metres_per_pixel", check_float(self.metres_per_pixel, "metres_per_pixel", min=1e-6))


@dataclass(frozen=True)
class Clean:
    """The cleaning stage. ``enabled=None``: the method's default (on for the classic parser;
    a network's checkpoint says, ``clean_input``, on for the shipped ones). ``params``: a
    :class:`roadgraph.cleaning.CleanParams` for the classic parser (None: the defaults)."""

    enabled: bool | None = None
    params: Any = None

    def __post_init__(self) -> None:
        if self.enabled is not None and not isinstance(self.enabled, bool):
            raise TypeError(f"clean: expected True, False or None, got {self.enabled!r}")
        if self.params is not None:
            if not isinstance(self.params, CleanParams):
                raise TypeError(f"clean params: expected a CleanParams, got {type(self.params).__name__}")
            object.__setattr__(self, "params", self.params.validate())

    @property
    def classic(self) -> Any:
        """The ``clean`` argument of :func:`roadgraph.classic.parse_batch_classic`: the
        parameters when given, else whether cleaning is on (the classic parser's default: on)."""
        return self.params if self.params is not None else (self.enabled is not False)


@dataclass(frozen=True)
class Restore:
    """The learned restorer. ``mode``: ``False`` (off), ``True`` (every input), ``"auto"``
    (every input is restored, and what is parsed is chosen per image: see
    :meth:`Parser._auto`; ``iou`` overrides its agreement threshold). ``checkpoint``: None (the
    shipped restorer), a path or a ``MaskRestorer``."""

    mode: Any = False
    checkpoint: Any = None
    iou: float | None = None

    def __post_init__(self) -> None:
        m = self.mode
        if isinstance(m, str):
            if m != "auto":
                # a path given as the mode: the old ``restore="path"`` form
                object.__setattr__(self, "checkpoint", m)
                object.__setattr__(self, "mode", True)
        elif not isinstance(m, bool):
            if m is None or isinstance(m, (int, float)):
                raise TypeError(f"restore: expected True, False, 'auto', a restorer checkpoint path or a MaskRestorer, got {m!r}")
            object.__setattr__(self, "checkpoint", m)  # a MaskRestorer given as the mode
            object.__setattr__(self, "mode", True)
        if self.iou is not None:
            object.__setattr__(self, "iou", check_float(self.iou, "iou", min=0.0, max=1.0))

    @property
    def on(self) -> bool:
        return self.mode is not False


@dataclass(frozen=True)
class Parse:
    """The parser. ``method``: ``"classic"``, ``"ae"``, ``"supervised"``; ``checkpoint``: a
    network's (None: the method's shipped model; ``"ae-denoise"``, a path or a module);
    ``settings``: the classic parser's :class:`~roadgraph.classic.ClassicParams` fields or a
    network's inference overrides (:func:`roadgraph.model.inference.parse_batch_ae`);
    ``device`` and ``batch_size`` for the networks."""

    method: str = "classic"
    checkpoint: Any = None
    settings: tuple[tuple[str, Any], ...] = ()
    device: Any = None
    batch_size: int = 32
    classic: Any = None

    def __post_init__(self) -> None:
        if self.method not in METHODS:
            raise ValueError(f"method: expected one of {', '.join(METHODS)}, got {self.method!r}")
        if isinstance(self.settings, Mapping):
            object.__setattr__(self, "settings", _frozen_mapping(self.settings, "settings"))
        object.__setattr__(self, "batch_size", check_int(self.batch_size, "batch_size", min=1))
        if self.method == "classic" and self.checkpoint is not None:
            raise ValueError("checkpoint: only for the networks (method 'ae' or 'supervised')")
        names = {k for k, _ in self.settings}
        if self.method == "classic":
            (self.classic or ClassicParams()).replace(
                **{k: v for k, v in self.settings if k != "thinning"}
            )  # names and checks them
        elif names - set(NETWORK_SETTINGS):
            raise TypeError(
                f"unknown setting(s) {sorted(names - set(NETWORK_SETTINGS))} for the network parser; it takes {', '.join(NETWORK_SETTINGS)}"
            )

    @property
    def network(self) -> bool:
        return self.method != "classic"

    @property
    def model(self) -> Any:
        """The network's checkpoint (name, path or module)."""
        if self.checkpoint is not None:
            return self.checkpoint
        return "supervised" if self.method == "supervised" else None


@dataclass(frozen=True)
class Check:
    """The skeleton check of a network's graph (:func:`roadgraph.support.support_layouts`; on a
    map :func:`roadgraph.support.support`). ``enabled=None``: off for layouts, on for maps
    parsed by a network."""

    enabled: bool | None = None
    params: Any = None

    def __post_init__(self) -> None:
        if self.enabled is not None and not isinstance(self.enabled, bool):
            raise TypeError(f"support: expected True or False, got {type(self.enabled).__name__} {self.enabled!r}")


@dataclass(frozen=True)
class Simplify:
    """Douglas-Peucker of the final graph's polylines at ``tol`` px (0: off)."""

    tol: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "tol", check_float(self.tol, "simplify", min=0.0))


#: ``restore="auto"`` leaves an input as it is when its road width lies this factor or more
#: outside the restorer's training widths (wider than 1.5 x their 95th percentile, or thinner
#: than their 5th / 1.5): a road the restorer never saw anything like.
RESTORE_FAR = 1.5

#: ``restore="auto"``: a dead end this near a border (px at 128 px, scaled with the image)
#: leaves the frame (:func:`roadgraph.graph.layout_defects`).
AUTO_MARGIN = 4.0

#: The named presets of :meth:`Parser.preset`: keyword arguments of :class:`Parser`.
PRESETS: dict[str, dict[str, Any]] = {
    "fast": dict(method="classic"),
    "robust": dict(method="classic", restore="auto"),
    "paper": dict(method="ae", clean=False, normalize=False),
}
#: The preset of ``rg.parse(x)`` / ``rg.parse_batch(x)`` (see ``docs/benchmarks.md``, "Presets").
DEFAULT_PRESET = "robust"


@dataclass(frozen=True, init=False, repr=False)
class Parser:
    """A road-graph parser: the stages :class:`Domain` -> :class:`Clean` -> :class:`Restore` ->
    :class:`Parse` -> :class:`Check` -> :class:`Simplify`, composed once and used for layouts,
    batches and maps.

    Build it from keywords (each goes to its stage) or from stage objects::

        Parser(method="ae", restore="auto")                    # keywords
        Parser(parsing=Parse("ae", checkpoint="ae-denoise"), check=Check(True))
        Parser.preset("robust")

    Parameters
    ----------
    method, checkpoint, device, batch_size, settings
        :class:`Parse`.
    normalize, width, metres_per_pixel
        :class:`Domain`.
    clean
        ``True`` / ``False`` / ``None`` or a ``CleanParams``: :class:`Clean`.
    restore
        ``False`` / ``True`` / ``"auto"`` / a restorer path: :class:`Restore`.
    support
        :class:`Check` (``True`` / ``False`` / ``None``).
    simplify
        :class:`Simplify` tolerance, px.
    """

    domain: Domain
    clean: Clean
    restore: Restore
    parsing: Parse
    check: Check
    simplify: Simplify

    def __init__(
        self,
        method: str | None = None,
        *,
        checkpoint: Any = None,
        restore: Any = None,
        support: bool | None = None,
        clean: Any = None,
        normalize: Any = None,
        width: float | None = None,
        metres_per_pixel: float | None = None,
        simplify: Any = None,
        device: Any = None,
        batch_size: int | None = None,
        settings: Mapping[str, Any] | None = None,
        domain: Domain | None = None,
        parsing: Parse | None = None,
        check: Check | None = None,
        **overrides: Any,
    ) -> None:
        parse = parsing
        if parse is None:
            sets = dict(settings or {})
            sets.update(overrides)
            classic = sets.pop("params", None)
            parse = Parse(
                method or "classic",
                checkpoint=checkpoint,
                settings=_frozen_mapping(sets, "settings"),
                device=device,
                batch_size=32 if batch_size is None else batch_size,
                classic=classic,
            )
        elif method is not None or checkpoint is not None or overrides:
            raise TypeError("Parser: give the parse stage either as parsing=Parse(...) or as keywords, not both")
        if domain is None:
            domain = Domain("auto" if normalize is None else normalize, width, metres_per_pixel)
        if isinstance(clean, Clean):
            clean_stage = clean
        elif clean is None or isinstance(clean, bool):
            clean_stage = Clean(clean)
        else:
            clean_stage = Clean(True, clean)
        restore_stage = restore if isinstance(restore, Restore) else Restore(False if restore is None else restore)
        check_stage = check if check is not None else Check(support)
        if check_stage.enabled and not parse.network:
            raise ValueError("support: only for the networks (method 'ae' or 'supervised'); the classic parser is the skeleton")
        object.__setattr__(self, "domain", domain)
        object.__setattr__(self, "clean", clean_stage)
        object.__setattr__(self, "restore", restore_stage)
        object.__setattr__(self, "parsing", parse)
        object.__setattr__(self, "check", check_stage)
        simplify_stage = simplify if isinstance(simplify, Simplify) else Simplify(0.0 if simplify is None else simplify)
        object.__setattr__(self, "simplify", simplify_stage)

    # -- construction --------------------------------------------------------------------------

    @classmethod
    def preset(cls, name: str, **overrides: Any) -> Parser:
        """A named preset (:data:`PRESETS`: ``"robust"``, ``"fast"``, ``"paper"``), with
        keyword overrides (``Parser.preset("robust", device="cuda")``)."""
        if name not in PRESETS:
            raise ValueError(f"preset: expected one of {', '.join(PRESETS)}, got {name!r}")
        return cls(**{**PRESETS[name], **overrides})

    @classmethod
    def default(cls) -> Parser:
        """The preset ``rg.parse(x)`` uses (:data:`DEFAULT_PRESET`)."""
        return cls.preset(DEFAULT_PRESET)

    def replace(self, **stages: Any) -> Parser:
        """A copy with whole stages replaced (``p.replace(check=Check(True))``)."""
        names = {f.name: f.type for f in dataclasses.fields(self)}
        unknown = set(stages) - set(names)
        if unknown:
            raise TypeError(f"replace: unknown stage(s) {sorted(unknown)}; the stages are {', '.join(names)}")
        stage_types = {f.name: type(getattr(self, f.name)) for f in dataclasses.fields(self)}
        for k, v in stages.items():
            if not isinstance(v, stage_types[k]):
                raise TypeError(
                    f"replace: {k} must be a {stage_types[k].__name__} stage, got {type(v).__name__} {v!r} "
                    f"(keywords such as {k}=... go to rg.Parser(...))"
                )
        new = object.__new__(Parser)
        for k in names:
            object.__setattr__(new, k, stages.get(k, getattr(self, k)))
        if new.check.enabled and not new.parsing.network:
            raise ValueError("support: only for the networks (method 'ae' or 'supervised')")
        return new

    def __repr__(self) -> str:
        parts = [f"method={self.parsing.method!r}"]
        if self.parsing.checkpoint is not None:
            parts.append(f"checkpoint={self.parsing.checkpoint!r}")
        parts += [f"{k}={v!r}" for k, v in self.parsing.settings]
        if self.restore.on:
            parts.append(f"restore={self.restore.mode!r}")
        if self.check.enabled:
            parts.append("support=True")
        if self.clean.enabled is False:
            parts.append("clean=False")
        if self.domain.normalize is False:
            parts.append("normalize=False")
        if self.simplify.tol:
            parts.append(f"simplify={self.simplify.tol:g}")
        return f"Parser({', '.join(parts)})"

    # -- layouts ---------------------------------------------------------------------------------

    def parse(self, image: Any) -> Graph:
        """Parse one road mask or probability map, shape (h, w), into a :class:`Graph`."""
        arr = np.asarray(image)
        if arr.ndim != 2:
            raise ValueError(f"image: expected a 2-D mask (h, w), got shape {arr.shape}")
        return self._run(arr[None], "image")[0]

    def parse_batch(self, images: Any) -> list[Graph]:
        """Parse a batch of masks or probability maps, (n, h, w) or a list of 2-D images of any
        sizes (the networks; the classic parser takes one size per call), into one
        :class:`Graph` per image, in that image's pixel frame."""
        return self._run(images, "images").graphs()

    def __call__(self, tiles: np.ndarray) -> GraphBatch:
        """A tile parser for :func:`roadgraph.maps.parse_map`: the graphs of :meth:`parse_batch`,
        packed as the parse stage made them (a :class:`~roadgraph.graph.GraphBatch`, a sequence
        of graphs the map merge takes without unpacking)."""
        return self._run(tiles, "tiles")

    def _run(self, images: Any, name: str) -> GraphBatch:
        if isinstance(images, np.ndarray) and images.ndim == 3 and images.shape[0] == 0:
            return GraphBatch.from_graphs([])
        seq = isinstance(images, (list, tuple))
        if seq and not self.parsing.network and images and len({np.shape(a) for a in images}) == 1:
            images, seq = np.stack([np.asarray(a) for a in images]), False
        if seq:
            if not images:
                return GraphBatch.from_graphs([])
            checked = [as_input(a, f"{name}[{k}]", ndim=(2,)) for k, a in enumerate(images)]
            x: Any = [a for a, _ in checked]
            soft = any(s for _, s in checked)
            if not self.parsing.network:
                raise ValueError(f"{name}: the classic parser takes images of one size per call; got several sizes")
        else:
            x, soft = as_input(images, name, ndim=(3,))
        return self._stages(x, soft, name)

    def _stages(self, x: Any, soft: bool, name: str) -> GraphBatch:
        """The stages after the input check (``x`` validated: uint8 masks or float32 maps)."""
        src = x
        if self.restore.on:
            x, far = self._restore(x, soft, name)
            if self.restore.mode == "auto":
                return self._auto(src, soft, x, name, far)
            soft = True
        return self._finish(x, soft, name)

    def _finish(self, x: Any, soft: bool, name: str) -> GraphBatch:
        graphs = self._parse(x, soft, name)
        if self.check.enabled:
            graphs = GraphBatch.from_graphs(support_layouts(graphs.graphs(), x, self.check.params, _soft=soft))
        if self.simplify.tol > 0:
            graphs = graphs.simplify(self.simplify.tol)
        return graphs

    def _auto(self, src: Any, src_soft: bool, restored: Any, name: str, far: np.ndarray) -> GraphBatch:
        """``restore="auto"``: per image, the input as it is, a restoration, or part of one.

        Behind the classic parser: the input as it is far outside the restorer's widths, else
        the vetted restoration (:func:`~roadgraph.restoration.vet_restoration`: the removals and
        the gap bridges of the restorer), or the whole restoration where the input disagrees
        with it (IoU below ``iou``, default :data:`~roadgraph.restoration.AUTO_WHOLE_IOU`) and
        its classic graph has fewer road defects (:func:`~roadgraph.graph.layout_defects`) than
        the vetted one's. Behind a network: the input as it is where it agrees with its
        restoration at IoU ``iou`` or more (default :data:`~roadgraph.restoration.AUTO_IOU`) or
        lies far outside the restorer's widths, else the whole restoration."""
        seq = isinstance(src, (list, tuple))
        ious = agreement(src, restored, _soft=src_soft)
        if self.parsing.network:
            keep = far | (ious >= (AUTO_IOU if self.restore.iou is None else self.restore.iou))
            return self._groups(((keep, src, src_soft), (~keep, restored, True)), seq, name)
        vetted = vet_restoration(src, restored, _soft=src_soft)
        idx = np.flatnonzero(~far & (ious < (AUTO_WHOLE_IOU if self.restore.iou is None else self.restore.iou)))
        whole = np.zeros(len(far), bool)
        if len(idx):
            cand_v = [vetted[i] for i in idx.tolist()] if seq else np.asarray(vetted)[idx]
            cand_r = [restored[i] for i in idx.tolist()] if seq else np.asarray(restored)[idx]
            margin = [AUTO_MARGIN * min(np.shape(src[i])) / LAYOUT_SIZE for i in idx.tolist()]
            gv = self._classic(cand_v, src_soft)
            gr = self._classic(cand_r, True)
            whole[idx] = layout_defects(gr, margin) < layout_defects(gv, margin)
        return self._groups(((far, src, src_soft), (~far & ~whole, vetted, src_soft), (whole, restored, True)), seq, name)

    def _groups(self, groups: Sequence[tuple[np.ndarray, Any, bool]], seq: bool, name: str) -> GraphBatch:
        """:meth:`_finish` of each group ``(which images, their images, soft)``, in order."""
        out: list[Graph | None] = [None] * len(groups[0][0])
        for mask, part_src, soft in groups:
            sel = np.flatnonzero(mask)
            if not len(sel):
                continue
            part = [part_src[i] for i in sel.tolist()] if seq else np.asarray(part_src)[sel]
            for i, g in zip(sel.tolist(), self._finish(part, soft, name)):
                out[i] = g
        return GraphBatch.from_graphs(out)  # type: ignore[arg-type]  # every slot is filled

    def _classic(self, x: Any, soft: bool) -> list[Graph]:
        """Classic graphs of ``x``: this parser's classic settings, or the classic defaults
        (cleaning on) behind a network; one call per image for a list."""
        p = self.parsing
        if p.network:
            params, clean, settings = None, True, {}
        else:
            params, settings = p.classic, dict(p.settings)
            clean = self.clean.classic
        if isinstance(x, (list, tuple)):
            return [parse_batch_classic(np.asarray(a)[None], params, clean=clean, _soft=soft, **settings)[0] for a in x]
        return parse_batch_classic(x, params, clean=clean, _soft=soft, **settings)

    # -- stages ----------------------------------------------------------------------------------

    def _restore(self, x: Any, soft: bool, name: str) -> tuple[Any, np.ndarray]:
        """The restorer on ``x``, each image mapped into its width domain and back, and which
        images lie far outside the widths it was trained on (by :data:`RESTORE_FAR` or more).
        With ``restore="auto"`` those are not restored at all (returned as they are): on the
        validation sets a rescaled restore of roads far wider than the restorer's loses more
        than it mends (synthetic layouts at 20 px, classic parser behind it: triplet F1 87 %
        without the restorer, 60 % with it), while a noisy mask whose ragged roads merely
        measure a little outside is restored (rescaled) as with ``restore=True``."""
        dom = restorer_domain(self.restore.checkpoint)
        dev = self.parsing.device
        n = len(x)
        if dom is None:
            _no_domain("restore", self.domain.normalize)
            return (
                restore(x, self.restore.checkpoint, device=dev, _name=name, _soft=soft)
                if not isinstance(x, (list, tuple))
                else [
                    restore(a, self.restore.checkpoint, device=dev, _name=f"{name}[{k}]", _soft=np.asarray(a).dtype.kind == "f")
                    for k, a in enumerate(x)
                ]
            ), np.zeros(n, bool)
        items = list(x) if isinstance(x, (list, tuple)) else None
        imgs = items if items is not None else list(x)
        if self.domain.width is not None:
            widths = np.full(len(imgs), self.domain.width, np.float32)
        else:
            widths = np.array([measure_widths(a)[0] for a in imgs], np.float32) if items is not None else measure_widths(x)
        ones = np.ones(len(imgs))
        if self.domain.normalize is False:
            warn_outside(widths, ones, dom, "restore", stacklevel=5)
            bad = np.zeros(len(imgs), bool)
        else:
            # the training widths, not the central band: a rescale is not free (the restored map
            # is resized back), so only an input the restorer did not see is rescaled
            bad = out_of_domain(widths, ones, dom, band=False)
        lo, hi = dom.widths
        far = bad & ((widths > RESTORE_FAR * hi) | (widths < lo / RESTORE_FAR))
        if items is None and not bad.any():
            return restore(x, self.restore.checkpoint, device=dev, _name=name, _soft=soft), far
        out = []
        for k, a in enumerate(imgs):
            if far[k] and self.restore.mode == "auto":
                out.append(a)  # outside the restorer's widths: parsed as it is
            elif bad[k]:
                f = dom.width / float(widths[k])
                small = rescale(
                    np.asarray(a, np.float32) if np.asarray(a).dtype.kind == "f" else (np.asarray(a) != 0).astype(np.float32), f
                )
                r = restore(np.clip(small, 0.0, 1.0), self.restore.checkpoint, device=dev, _name=f"{name}[{k}]", _soft=True)

                out.append(np.clip(cv2.resize(r, (a.shape[1], a.shape[0]), interpolation=cv2.INTER_LINEAR), 0.0, 1.0))
            else:
                out.append(
                    restore(a, self.restore.checkpoint, device=dev, _name=f"{name}[{k}]", _soft=np.asarray(a).dtype.kind == "f")
                )
        if items is not None:
            return out, far
        if any(np.asarray(o).dtype != np.float32 for o in out):
            out = [
                np.asarray(o, np.float32) if np.asarray(o).dtype.kind == "f" else (np.asarray(o) != 0).astype(np.float32)
                for o in out
            ]
        return np.stack(out), far

    def _parse(self, x: Any, soft: bool, name: str) -> GraphBatch:
        p = self.parsing
        settings = dict(p.settings)
        if not p.network:
            clean: Any = self.clean.classic
            batch = GraphBatch.from_graphs(parse_batch_classic(x, p.classic, clean=clean, _soft=soft, _packed=True, **settings))
            if self.domain.normalize != "auto" or isinstance(x, (list, tuple)):
                return batch
            # the classic parser's own domain stage: roads far wider than its rules' reach are
            # parsed again from their graph drawn thinner (roadgraph.domain.redraw_wide_classic)
            params = (p.classic or ClassicParams()).replace(**{k: v for k, v in settings.items() if k != "thinning"})
            idx, drawn = redraw_wide_classic(np.asarray(x), soft, params, clean)
            if not len(idx):
                return batch
            graphs = batch.graphs()
            for i, g in zip(idx.tolist(), parse_batch_classic(drawn, p.classic, clean=clean, _soft=False, **settings)):
                graphs[i] = g
            return GraphBatch.from_graphs(graphs)
        from .model.inference import model_domain, parse_batch_ae  # deferred: torch

        if self.clean.enabled is not None:
            settings["clean_input"] = self.clean.enabled
        if self.domain.metres_per_pixel is not None:
            _warn_extent(x, self.domain.metres_per_pixel, f"parse ({p.method})")
        dom = model_domain(p.model, p.device)
        if dom is None:
            _no_domain(f"parse ({p.method})", self.domain.normalize)
        else:
            x = to_framed_domain(x, dom, normalize=self.domain.normalize, width=self.domain.width, what=f"parse ({p.method})")
        batch = parse_batch_ae(
            x, p.model, batch_size=p.batch_size, device=p.device, _name=name, _soft=soft, _packed=True, **settings
        )
        return GraphBatch.from_graphs(batch)  # as it is (a list, of a stand-in parser: packed)

    # -- maps ------------------------------------------------------------------------------------

    def parse_map(
        self, map: Any, *, tile: int | None = None, overlap: int | None = None, options: MapOptions | None = None, **kw: Any
    ) -> Graph:
        """Parse a map of any size by tiles into one :class:`Graph` in map pixels.

        ``map``, ``tile``, ``overlap``, ``options`` (a :class:`roadgraph.maps.MapOptions`) and
        ``kw`` (its fields: ``engine``, ``progress``, ``soft``, ``batch_size``, the merging
        parameters, ``exact``, ``support``, ...; and ``rows`` / ``context`` of the classic
        strips) are those of :func:`roadgraph.maps.parse_map`. The stages on a whole map: the restorer, with
        ``restore=True``, restores the whole map first (in windows; mapped into its width domain
        by one rescale for the map; ``restore="auto"`` leaves a map as it is: on the Helsinki
        raster restoring lowered APLS clean and corrupted alike); the domain stage measures the map's road width once and hands it to every
        tile, so that all are mapped alike; the parse stage parses the tiles (the classic parser
        by its seamless strips); the check stage is on for the networks unless the parser turns
        it off (``Check(False)``); the simplify stage runs on the merged graph."""
        p = self
        strips: dict[str, Any] = {k: kw.pop(k) for k in STRIP_OPTIONS if k in kw}
        kw.update({k: v for k, v in (("tile", tile), ("overlap", overlap)) if v is not None})
        opts = MapOptions.of(options, **kw)
        if strips and p.parsing.network:
            raise ValueError(f"{', '.join(sorted(strips))}: options of the classic parser's map strips, not of a network")
        if opts.exact and p.parsing.network:
            raise ValueError("exact: only for method 'classic' (the seamless classic map parse)")
        if p.restore.mode == "auto":
            # a map is parsed as it is: on the Helsinki raster, restoring lowered APLS both clean
            # (0.951 -> 0.926, block by block) and with the map corruption (0.932 -> 0.908); the
            # restorer was trained on ego layouts (restore=True restores a map all the same)
            p = p.replace(restore=Restore(False))
        if p.restore.on:
            if hasattr(map, "read_rows") or opts.engine != "local":
                raise ValueError(
                    "restore: a map read by windows or parsed on Dask is not restored here; restore it first "
                    "(rg.restore on the array, or `roadgraph restore MAP --out RESTORED.tif`), then parse the result"
                )
            m, prob = _map_input(map, opts.soft)
            src: np.ndarray = m if prob is None else prob  # type: ignore[assignment]  # one of the two is set
            restored_batch, _ = p._restore(src[None], prob is not None, "map")
            restored = restored_batch[0]
            map, opts = restored, MapOptions.of(opts, soft=restored.dtype.kind == "f")
            p = p.replace(restore=Restore(False))
        scale = None
        if p.parsing.network and p.domain.normalize == "auto" and p.domain.metres_per_pixel is not None:
            map, scale = _to_layout_scale(map, p.domain.metres_per_pixel, opts.soft)
        if p.parsing.network and p.domain.normalize == "auto" and p.domain.width is None:
            w = _map_width(map, opts.soft)
            if w > 0:  # a map without road in its centre: the tiles are measured one by one
                p = p.replace(domain=Domain("auto", w, p.domain.metres_per_pixel))
        if p.domain.metres_per_pixel is not None:  # the tiles are layouts of the map: no extent warning
            p = p.replace(domain=Domain(p.domain.normalize, p.domain.width))
        support = opts.support
        if support is None:
            support = p.check.enabled if p.check.enabled is not None else p.parsing.network
        opts = MapOptions.of(opts, support=bool(support))
        if p.parsing.network:
            g = parse_map_resolved(map, p.replace(check=Check(False)), opts)
        else:
            exact_kw: dict[str, Any] = dict(p.parsing.settings)
            if p.parsing.classic is not None:
                exact_kw["params"] = p.parsing.classic
            if p.clean.params is not None or p.clean.enabled is False:
                exact_kw["clean"] = p.clean.params if p.clean.params is not None else False
            exact_kw.update(strips)
            g = parse_map_resolved(map, p, opts, classic=True, exact_kwargs=exact_kw)
        if scale is not None:  # back to the caller's pixels
            (fx, fy), (w0, h0) = scale
            g = Graph._trusted(np.ascontiguousarray(g.nodes * np.array([fx, fy], np.float32)), g.edges, w0, h0)
        if p.simplify.tol > 0:
            g = simplify_batch([g], p.simplify.tol)[0]
        return g


#: The ground resolution of the layouts the networks were trained on (m/px): the extent of the
#: OSM patches over their size (:data:`roadgraph.osm.PATCH_DEFAULTS`, 40 m at 128 px).
LAYOUT_MPP = float(PATCH_DEFAULTS["extent_m"]) / float(PATCH_DEFAULTS["size"])

#: :meth:`Parser.parse_map` with a network resamples a map whose given resolution lies more
#: than this factor from :data:`LAYOUT_MPP` either way (Helsinki at 0.6 m/px, the auto-encoder:
#: APLS 0.880 as it is, 0.930 resampled; 0.938 at 0.3125 m/px).
MAP_SCALE_TOLERANCE = 1.25


def _to_layout_scale(map: Any, mpp: float, soft: bool | None) -> tuple[Any, Any]:
    """``map`` resampled to :data:`LAYOUT_MPP` when ``mpp`` lies more than
    :data:`MAP_SCALE_TOLERANCE` from it, with ``((fx, fy), (width, height))``: the factors
    that take its pixels back to the map's, and the map's size (None: left as it is). A map
    read by windows is left as it is, with a :class:`~roadgraph.domain.DomainWarning`."""
    f = float(mpp) / LAYOUT_MPP
    if 1.0 / MAP_SCALE_TOLERANCE <= f <= MAP_SCALE_TOLERANCE:
        return map, None
    if hasattr(map, "read_rows"):
        warnings.warn(
            f"parse_map: the map's {mpp:g} m/px is not the {LAYOUT_MPP:g} m/px the networks were trained at, and a map "
            "read by windows is not resampled here; resample it first (e.g. gdalwarp -tr) for the best result",
            DomainWarning,
            stacklevel=4,
        )
        return map, None
    m, prob = _map_input(map, soft)
    src: np.ndarray = prob if prob is not None else np.asarray(m)
    h, w = src.shape
    nw, nh = max(1, int(round(w * f))), max(1, int(round(h * f)))
    if prob is not None:
        out: np.ndarray = np.clip(cv2.resize(prob, (nw, nh), interpolation=cv2.INTER_LINEAR), 0.0, 1.0)
    else:
        road = (src != 0).astype(np.float32)
        out = (cv2.resize(road, (nw, nh), interpolation=cv2.INTER_LINEAR) >= 0.5).view(np.uint8)
    return out, ((w / nw, h / nh), (w, h))


#: A network's input may cover this many times the ground of its training layouts before
#: :class:`Domain` warns that it is a map (:meth:`Parser.parse_map` tiles maps into layouts).
EXTENT_FACTOR = 1.5


def _warn_extent(x: Any, mpp: float, what: str) -> None:
    """A :class:`roadgraph.domain.DomainWarning` when an image of ``x`` covers more than
    :data:`EXTENT_FACTOR` times the networks' layout extent at ``mpp`` metres per pixel."""
    side = max(max(np.shape(a)[-2:]) for a in x) if isinstance(x, (list, tuple)) else max(np.shape(x)[1:])
    extent, layout = float(side) * mpp, float(PATCH_DEFAULTS["extent_m"])
    if extent > EXTENT_FACTOR * layout:
        warnings.warn(
            f"{what}: an image covers {extent:.0f} m, the networks parse ego layouts of {layout:.0f} m; "
            "parse a map with Parser.parse_map (tiles of layout size)",
            DomainWarning,
            stacklevel=5,
        )


def _no_domain(what: str, normalize: Any) -> None:
    """A :class:`roadgraph.domain.DomainWarning` that a model given as a module records no domain."""
    if normalize is False:
        return

    warnings.warn(
        f"{what}: the model was given as a module that records no training domain (load it from its file, "
        "roadgraph.model.checkpoint.load_model, to map inputs into it); its inputs are parsed as they are",
        DomainWarning,
        stacklevel=5,
    )


def _map_width(map: Any, soft: bool | None) -> float:
    """The road width of a whole map, px (:func:`roadgraph.domain.measure_widths`), measured once
    on its central window of at most :data:`MAP_WIDTH_WINDOW` px a side (an array's, or the
    rows a window source reads there), so that every tile is mapped into a network's domain
    alike."""
    k = MAP_WIDTH_WINDOW
    if hasattr(map, "read_rows"):
        h = int(map.height)
        y0 = max(0, h // 2 - k // 2)
        win = np.asarray(map.read_rows(y0, min(h, y0 + k)))
    else:
        m, prob = _map_input(map, soft)
        win = m if prob is None else prob  # type: ignore[assignment]  # one of the two is set
    h, w = win.shape
    y0, x0 = max(0, h // 2 - k // 2), max(0, w // 2 - k // 2)
    return float(measure_widths(np.ascontiguousarray(win[y0 : y0 + k, x0 : x0 + k]))[0])


#: Side (px) of the central window a map's road width is measured on (:meth:`Parser.parse_map`).
MAP_WIDTH_WINDOW = 4096


def parser_from(spec: Any = None, *, method: str | None = None, kwargs: Mapping[str, Any] | None = None) -> Parser:
    """The :class:`Parser` an entry point's arguments name: a Parser as it is, a preset name, a
    method name (``Parser(method=...)``), or None (the default preset); ``kwargs`` are the old
    keyword forms (``restore=``, ``support=``, ``checkpoint=``, settings), applied on top."""
    kw = dict(kwargs or {})
    if isinstance(spec, Parser):
        if kw or method is not None:
            raise TypeError("parser: give a Parser or keyword settings, not both")
        return spec
    if spec is None and method is None:
        return Parser.preset(DEFAULT_PRESET, **kw) if kw else Parser.default()
    name = spec if spec is not None else method
    if not isinstance(name, str):
        raise TypeError(f"parser: expected a Parser, a preset or a method name, got {type(name).__name__}")
    if name in PRESETS and name not in METHODS:
        return Parser.preset(name, **kw)
    return Parser(name, **kw)


#: What :func:`roadgraph.maps.parse_map` calls on a batch of tiles (a Parser is one).
TileParser = Callable[[np.ndarray], Sequence[Graph]]
