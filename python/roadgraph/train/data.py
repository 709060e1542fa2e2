"""Training data: a synthetic sub-batch from the Rust generator and a real sub-batch from a
folder of road masks. Every batch is a pure function of (seed, step), so a resumed run sees
exactly the batches the uninterrupted run would have seen."""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Callable

import numpy as np

from .._defaults import LAYOUT_SIZE

__all__ = [
    "step_seed",
    "load_mask_folder",
    "MixedBatches",
    "default_synth",
    "synth_mix",
    "split_counts",
    "corruption_mix",
    "CorruptInputs",
    "measure_domain",
    "Augment",
    "merge_domains",
    "run_domain",
    "DOMAIN_QUANTILES",
]

#: Quantiles of the per-sample road width that :func:`measure_domain` records as the
#: ``train_widths`` range of a checkpoint (the central 90 % of its training layouts).
DOMAIN_QUANTILES = (0.05, 0.95)
#: Training steps whose clean layouts a run measures for its recorded domain (at batch 32:
#: 256 layouts), and the ``source`` note it stores.
DOMAIN_STEPS = 8
DOMAIN_NOTE = "the clean layouts of the run's first 8 training steps"


def step_seed(seed: int, step: int, stream: int = 0, rank: int = 0) -> int:
    """A well-mixed 32-bit seed for (seed, step, stream) and, under data-parallel training,
    the process ``rank``: rank 0 draws exactly what a single-process run draws, every other
    rank its own stream."""
    words = [int(seed), int(step), int(stream)] + ([int(rank)] if rank else [])
    return int(np.random.SeedSequence(words).generate_state(1)[0])


def synth_mix(params: dict | Sequence[dict] | None) -> list[tuple[float, dict]]:
    """Normalise generator parameters to a weighted mix ``[(weight, params), ...]``.

    ``None`` / ``{}`` -> the generator's defaults; one dict -> that set alone; a list of dicts
    -> a mix, each dict's optional ``"weight"`` key (default 1) giving its share of every
    synthetic sub-batch, e.g. ``[{"weight": 1}, {"weight": 1, "width": 6, "width_jitter": 1.5}]``
    = half paper defaults, half wide roads.
    """
    if params is None:
        return [(1.0, {})]
    items = [params] if isinstance(params, dict) else list(params)
    if not items:
        raise ValueError("synthetic parameters: empty list")
    out = []
    for k, it in enumerate(items):
        if not isinstance(it, dict):
            raise ValueError(f"synthetic parameters[{k}]: expected an object, got {type(it).__name__}")
        it = dict(it)
        w = it.pop("weight", 1.0)
        if isinstance(w, bool) or not isinstance(w, (int, float)) or not w > 0 or w != w or w == float("inf"):
            raise ValueError(f"synthetic parameters[{k}]: weight must be a positive number, got {w!r}")
        out.append((float(w), it))
    return out


def split_counts(n: int, weights: Sequence[float]) -> list[int]:
    """Split ``n`` into integer parts proportional to ``weights`` (largest remainders, ties to
    the earlier part); the parts sum to ``n``."""
    w = np.asarray(weights, dtype=np.float64)
    exact = n * w / w.sum()
    parts = np.floor(exact).astype(np.int64)
    rest = n - int(parts.sum())
    order = np.argsort(-(exact - parts), kind="stable")
    parts[order[:rest]] += 1
    return parts.tolist()


def default_synth() -> Callable:
    """``roadgraph.synth.generate`` (the Rust generator)."""
    try:
        from ..synth import generate
    except ImportError as e:  # pragma: no cover - depends on the build
        raise RuntimeError(f"roadgraph.synth is not available ({e})") from None
    return generate


def load_mask_folder(path: str, size: int = LAYOUT_SIZE, limit: int | None = None) -> np.ndarray:
    """All road masks under ``path`` (recursively, sorted by path; any format OpenCV reads) as
    (n, size, size) uint8 0/1, loaded by :class:`roadgraph.data.BevFolder` (the loader of
    ``roadgraph eval``): binarised at half range (``threshold=127.5`` on the 0..255 scale),
    resized with :func:`roadgraph.data.resize_mask`, roads as drawn (no width normalisation).
    An empty or missing folder gives an empty array."""
    from ..data.folder import BevFolder, list_images

    files = list_images(path) if os.path.isdir(path) else []
    if limit is not None:
        files = files[:limit]
    if not files:
        return np.zeros((0, size, size), np.uint8)
    ds = BevFolder(path, files=files, size=size, threshold=127.5, width=None, labels=None)
    return ds.arrays()[0]


def _loguniform(rng: np.random.Generator, lo: float, hi: float) -> float:
    return float(np.exp(rng.uniform(np.log(lo), np.log(hi)))) if hi > lo else float(lo)


def _resample(img: np.ndarray, size: int) -> np.ndarray:
    """A 0/1 mask resized to ``size`` x ``size`` (area averaging down, bilinear up), road where
    the resized value is >= 0.5: the edges a resize of a mask leaves."""
    import cv2

    f = img.astype(np.float32)
    interp = cv2.INTER_AREA if img.shape[0] > size else cv2.INTER_LINEAR
    return (cv2.resize(f, (size, size), interpolation=interp) >= 0.5).astype(np.uint8)


@dataclass(frozen=True)
class Augment:
    """Width and scale augmentation of training layouts (:class:`MixedBatches`); everything off
    by default (the recorded recipes of the shipped weights). Every draw is a function of the
    run's seed and the sample's index, so batches stay pure functions of (seed, step).

    Attributes
    ----------
    widths : (lo, hi) px or None
        Synthetic layouts: each sample gets its own road width, log-uniform in [lo, hi] (as many
        samples per octave; ``(3, 24)`` covers the thin masks of segmentation networks up to a
        full carriageway at 128 px / 40 m). The parameter set's ``width_jitter`` scales with it
        (the same relative spread between the roads of a sample). Real masks: a share
        ``real_redraw`` of them is redrawn at a width drawn the same way
        (:func:`roadgraph.imaging.normalize_width`: skeleton, then a disc per skeleton pixel).
    scale : (lo, hi) or None
        Resampling: a share ``scale_share`` of the layouts is drawn at ``s`` times the training
        size (``s`` log-uniform in [lo, hi]; road width scaled by ``s`` too, so the width
        distribution stays that of ``widths``) and resized to the training size (area averaging
        down, bilinear up, road at >= 0.5): the edges of a mask that was resized, as the domain
        stage resizes every input to the size a network was trained at. Real masks are resized
        to ``s`` times their size and back.
    scale_share : float in [0, 1]
    real_redraw : float in [0, 1]
        Share of real masks redrawn at a random width (with ``widths`` only).
    """

    widths: tuple[float, float] | None = None
    scale: tuple[float, float] | None = None
    scale_share: float = 0.5
    real_redraw: float = 0.5

    def __post_init__(self) -> None:
        for name, lo_min in (("widths", 1.0), ("scale", 0.125)):
            v = getattr(self, name)
            if v is None:
                continue
            ok = isinstance(v, (tuple, list)) and len(v) == 2
            ok = ok and all(isinstance(x, (int, float)) and not isinstance(x, bool) and np.isfinite(x) for x in v)
            if not ok or not lo_min <= v[0] <= v[1] <= (64.0 if name == "widths" else 8.0):
                raise ValueError(f"augmentation {name}: expected (lo, hi) with {lo_min} <= lo <= hi, got {v!r}")
            object.__setattr__(self, name, (float(v[0]), float(v[1])))
        for name in ("scale_share", "real_redraw"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not 0.0 <= v <= 1.0:
                raise ValueError(f"augmentation {name}: must lie in [0, 1], got {v!r}")

    def __bool__(self) -> bool:
        return self.widths is not None or (self.scale is not None and self.scale_share > 0)

    @classmethod
    def from_config(cls, cfg: Any) -> Augment:
        """The ``aug_*`` fields of a training config (:class:`~roadgraph.train.config.TrainConfig`,
        :class:`~roadgraph.train.restorer.RestorerTrainConfig`)."""
        return cls(
            widths=tuple(cfg.aug_widths) if cfg.aug_widths is not None else None,
            scale=tuple(cfg.aug_scale) if cfg.aug_scale is not None else None,
            scale_share=cfg.aug_scale_share,
            real_redraw=cfg.aug_real_redraw,
        )

    def _rng(self, seed: int, index: int, stream: int) -> np.random.Generator:
        return np.random.default_rng([int(seed) & 0xFFFFFFFF, int(index) & ((1 << 63) - 1), 0xA06, stream])

    def synthetic(self, gen: Callable, n: int, seed: int, size: int, params: dict, offset: int = 0) -> Any:
        """``n`` synthetic layouts (samples ``offset ..`` of ``seed``), each at its own width and
        scale; a :class:`roadgraph.synth.SyntheticBatch` (graphs in normalised coordinates,
        which a resize keeps)."""
        from ..synth import DEFAULTS, SyntheticBatch

        base_w = float(params.get("width", DEFAULTS["width"]))
        base_j = float(params.get("width_jitter", DEFAULTS["width_jitter"]))
        parts = []
        for i in range(n):
            idx = int(offset) + i
            rng = self._rng(seed, idx, 0)
            w = _loguniform(rng, *self.widths) if self.widths is not None else base_w
            s = 1.0
            if self.scale is not None and rng.random() < self.scale_share:
                s = _loguniform(rng, *self.scale)
            big = max(16, int(round(size * s)))
            k = big / size
            p = dict(params, width=w * k, width_jitter=base_j * (w / base_w if base_w > 0 else 1.0) * k)
            b = gen(1, seed=seed, size=big, offset=idx, **p)
            img = np.asarray(b.images[0], np.uint8)
            parts.append((img if big == size else _resample(img, size), b))
        images = np.stack([im for im, _ in parts])
        bs = [b for _, b in parts]
        return SyntheticBatch(
            images=images,
            nodes=np.concatenate([np.asarray(b.nodes) for b in bs]),
            adjacency=np.concatenate([np.asarray(b.adjacency) for b in bs]),
            num_nodes=np.concatenate([np.asarray(b.num_nodes) for b in bs]),
            size=size,
        )

    def real(self, masks: np.ndarray, seed: int) -> np.ndarray:
        """Real masks (n, s, s) 0/1, a share redrawn at a random width and a share resampled;
        draws from ``seed`` (the batch's own stream)."""
        if not self:
            return masks
        from ..imaging import normalize_width

        out = np.array(masks, np.uint8, copy=True)
        size = out.shape[-1]
        for j in range(len(out)):
            rng = self._rng(seed, j, 1)
            if self.widths is not None and rng.random() < self.real_redraw and out[j].any():
                out[j] = normalize_width(out[j], _loguniform(rng, *self.widths))
            if self.scale is not None and rng.random() < self.scale_share:
                small = max(16, int(round(size * _loguniform(rng, *self.scale))))
                if small != size:
                    out[j] = _resample(_resample(out[j], small), size)
        return out


class MixedBatches:
    """Batch ``step`` = ``n_syn`` synthetic layouts (seeded by (seed, step)) followed by
    ``batch - n_syn`` real masks drawn with replacement from ``real`` (and flipped left-right
    at random: the ego vehicle stays at the bottom centre). Without real masks the whole batch
    is synthetic. ``synth_params`` is one generator parameter set or a weighted mix of them
    (:func:`synth_mix`); a mix splits every synthetic sub-batch by :func:`split_counts`, each
    part from its own seed stream.

    Data-parallel training: ``batch`` is the per-process batch. Process ``rank`` of
    ``world_size`` draws its own synthetic layouts: indices ``[rank n, (rank + 1) n)`` of the
    synthetic sub-batch a single process with the global batch would draw (the generator's
    ``offset``; ``n`` = this process's synthetic count), so the processes' synthetic layouts
    together are exactly the single-process ones; it samples real masks from its own shard
    ``real[rank::world_size]`` with its own random stream (:func:`step_seed` with the rank).
    Rank 0 of a world of one is the single-process run.

    ``augment`` (:class:`Augment`): width and scale augmentation of the training layouts
    (synthetic and real; validation layouts, ``train=False``, never)."""

    def __init__(
        self,
        batch: int,
        synthetic_ratio: float,
        seed: int,
        real: np.ndarray | None = None,
        synth: Callable | None = None,
        size: int = LAYOUT_SIZE,
        flip: bool = True,
        synth_params: dict | Sequence[dict] | None = None,
        rank: int = 0,
        world_size: int = 1,
        augment: Augment | None = None,
    ) -> None:
        if batch < 1:
            raise ValueError("batch size must be >= 1")
        if not 0.0 <= synthetic_ratio <= 1.0:
            raise ValueError(f"synthetic ratio must lie in [0, 1], got {synthetic_ratio}")
        if not 0 <= rank < world_size:
            raise ValueError(f"rank {rank} outside a world of {world_size}")
        self.rank, self.world_size = int(rank), int(world_size)
        if real is not None and len(real) and world_size > 1:
            if len(real) < world_size:
                raise ValueError(f"real data: {len(real)} masks cannot be sharded over {world_size} processes")
            real = real[rank::world_size]
        self.real = real if real is not None and len(real) else None
        self.batch, self.seed, self.size, self.flip = batch, seed, size, flip
        self.n_syn = batch if self.real is None else int(round(batch * synthetic_ratio))
        if self.real is None and synthetic_ratio < 1.0 and real is not None:
            raise ValueError("real data folder holds no masks")
        self.synth = synth
        self.mix = synth_mix(synth_params)
        self.augment = augment if augment else None

    def step_seed(self, step: int, stream: int = 0) -> int:
        """:func:`step_seed` of this process's stream."""
        return step_seed(self.seed, step, stream, self.rank)

    def _gen(self):
        if self.synth is None:
            self.synth = default_synth()
        return self.synth

    def synthetic(self, n: int, seed: int, train: bool = True, offset: int = 0):
        """``n`` synthetic layouts of one parameter set: the first of the mix for training
        batches, the generator's defaults (the paper's samples) for validation (``train=False``);
        ``offset``: the generator's index of the first (passed on only when nonzero)."""
        kw = dict(self.mix[0][1]) if train else {}
        if train and self.augment is not None:
            return self.augment.synthetic(self._gen(), n, seed, self.size, kw, offset)
        if offset:
            kw["offset"] = int(offset)
        return self._gen()(n, seed=seed, size=self.size, **kw)

    def synthetic_images(self, n: int, step: int) -> np.ndarray:
        """(n, size, size) uint8: this process's part of the synthetic sub-batch of step
        ``step`` (the whole of it in a world of one), split over the mix."""
        if len(self.mix) == 1:
            seed = step_seed(self.seed, step, 0)
            return np.asarray(self.synthetic(n, seed, offset=self.rank * n).images, np.uint8)
        # the global sub-batch (n per process) split over the mix; this process takes the
        # index range [rank n, (rank + 1) n) of its concatenation
        lo, hi = self.rank * n, (self.rank + 1) * n
        parts, s0 = [], 0
        for k, (cnt, (_, kw)) in enumerate(zip(split_counts(n * self.world_size, [w for w, _ in self.mix]), self.mix)):
            a, b = max(lo, s0), min(hi, s0 + cnt)
            if b > a:
                seed = step_seed(self.seed, step, 2 + k)
                if self.augment is not None:
                    made = self.augment.synthetic(self._gen(), b - a, seed, self.size, kw, a - s0)
                else:
                    kw = dict(kw, offset=a - s0) if a > s0 else kw
                    made = self._gen()(b - a, seed=seed, size=self.size, **kw)
                parts.append(np.asarray(made.images, np.uint8))
            s0 += cnt
        return np.concatenate(parts, axis=0)

    def images(self, step: int) -> np.ndarray:
        """(batch, size, size) uint8 0/1."""
        parts = []
        if self.n_syn:
            parts.append(self.synthetic_images(self.n_syn, step))
        n_real = self.batch - self.n_syn
        if n_real:
            assert self.real is not None  # n_syn == batch without real images
            rng = np.random.default_rng(self.step_seed(step, 1))
            idx = rng.integers(0, len(self.real), n_real)
            r = self.real[idx]
            if self.flip:
                f = rng.random(n_real) < 0.5
                r = np.where(f[:, None, None], r[:, :, ::-1], r)
            if self.augment is not None:
                r = self.augment.real(r, self.step_seed(step, 5))
            parts.append(r)
        return np.concatenate(parts, axis=0)


#: Names accepted in a corruption mix; ``"none"`` = the clean layout.
CORRUPTION_LEVELS = ("none", "mild", "medium", "strong")


def corruption_mix(spec: str | dict | None) -> list[tuple[float, str | None]]:
    """Normalise a corruption mix to ``[(weight, preset or None), ...]``.

    ``spec``: ``None`` / ``""`` -> no corruption (``[]``); a dict ``{"none": 1, "mild": 1, ...}``;
    or the CLI's string ``"none:1,mild:1,medium:1,strong:1"`` (a name without ``:weight`` weighs 1).
    Names are :data:`CORRUPTION_LEVELS`; weights are positive numbers.
    """
    if spec is None or spec == "" or spec == {}:
        return []
    if isinstance(spec, str):
        items = {}
        for part in spec.split(","):
            name, _, w = part.strip().partition(":")
            try:
                items[name.strip()] = float(w) if w.strip() else 1.0
            except ValueError:
                raise ValueError(f"corruption mix: weight of {name.strip()!r} is not a number: {w!r}") from None
        spec = items
    if not isinstance(spec, dict):
        raise ValueError(f"corruption mix: expected a dict or 'name:weight,...', got {type(spec).__name__}")
    out: list[tuple[float, str | None]] = []
    for name, w in spec.items():
        if name not in CORRUPTION_LEVELS:
            raise ValueError(f"corruption mix: unknown level {name!r} (one of {', '.join(CORRUPTION_LEVELS)})")
        if isinstance(w, bool) or not isinstance(w, (int, float)) or not w > 0 or w == float("inf"):
            raise ValueError(f"corruption mix: weight of {name!r} must be a positive number, got {w!r}")
        out.append((float(w), None if name == "none" else name))
    return out


class CorruptInputs:
    """On-the-fly corruption of training inputs (the targets stay the clean layouts).

    Each image of batch ``step`` gets one level of ``mix`` (:func:`corruption_mix`), drawn with
    the weights, and is corrupted by :func:`roadgraph.corrupt` as a probability map; a share
    ``soft`` of the corrupted images is kept soft (float probabilities, as a network's prediction
    arrives), the rest is thresholded at 0.5 (a binary prediction). Everything is a function of
    (seed, step): a resumed run corrupts exactly as the uninterrupted one. ``corrupt`` replaces
    :func:`roadgraph.corrupt` (same signature), e.g. in tests. ``clean=True``: every input of
    the batch then goes through :func:`roadgraph.cleaning.clean_batch`, as it does at inference
    for a model with ``clean_input`` on (the network learns what the cleaning stage leaves).
    """

    def __init__(
        self,
        mix: str | dict | None,
        seed: int,
        soft: float = 0.0,
        corrupt: Callable | None = None,
        clean: bool = False,
        rank: int = 0,
    ) -> None:
        self.mix = corruption_mix(mix)
        self.rank = int(rank)  # data-parallel process: its own draws (rank 0 = the single-process run)
        if not 0.0 <= soft <= 1.0:
            raise ValueError(f"soft share: must lie in [0, 1], got {soft}")
        self.seed, self.soft, self.clean = int(seed), float(soft), bool(clean)
        self._corrupt = corrupt

    def __bool__(self) -> bool:
        return any(p is not None for _, p in self.mix)

    def _fn(self) -> Callable:
        if self._corrupt is None:
            from ..corruption import corrupt

            self._corrupt = corrupt
        return self._corrupt

    def __call__(self, images: np.ndarray, step: int) -> np.ndarray:
        """(n, h, w) clean uint8 0/1 -> (n, h, w) float32 inputs in [0, 1]."""
        x = np.asarray(images, np.float32)
        if not self or len(x) == 0:
            return x
        rng = np.random.default_rng(step_seed(self.seed, step, 3, self.rank))
        w = np.asarray([m[0] for m in self.mix], np.float64)
        level = rng.choice(len(self.mix), size=len(x), p=w / w.sum())
        keep_soft = rng.random(len(x)) < self.soft
        out = x.copy()
        for k, (_, preset) in enumerate(self.mix):
            idx = np.nonzero(level == k)[0]
            if preset is None or len(idx) == 0:
                continue
            prob = np.asarray(
                self._fn()(images[idx], preset, seed=step_seed(self.seed, step, 10 + k, self.rank), soft=True), np.float32
            )
            out[idx] = np.where(keep_soft[idx, None, None], prob, (prob >= 0.5).astype(np.float32))
        if self.clean:
            from ..cleaning import clean_batch

            out = clean_batch(out).astype(np.float32)
        return out


def measure_domain(images: np.ndarray, note: str | None = None) -> dict:
    """The road-width domain of training layouts, as every checkpoint records it (``extra["domain"]``,
    read back by :func:`roadgraph.model.checkpoint.training_domain`).

    Parameters
    ----------
    images : ndarray, (n, s, s), clean road masks (nonzero = road) or probability maps
        A sample of the layouts a run trains on (a few hundred), as they reach the network.
    note : str, optional
        Where the sample came from (stored as ``source``).

    Returns
    -------
    dict
        ``input_size`` (s, px), ``train_width`` (median road width, px), ``train_widths``
        ([lo, hi]: the :data:`DOMAIN_QUANTILES` of the per-sample widths, px),
        ``train_widths_quartiles`` ([q1, q3]), ``samples`` (layouts with road measured) and
        ``estimator`` (``roadgraph.domain.measure_widths``, the width the domain stage measures
        inputs with). Widths are rounded to 0.01 px.
    """
    from ..domain import measure_widths

    a = np.asarray(images)
    if a.ndim != 3 or a.shape[1] != a.shape[2]:
        raise ValueError(f"images: expected (n, s, s) square layouts, got shape {a.shape}")
    w = measure_widths(a).astype(np.float64)
    w = w[w > 0]
    if len(w) == 0:
        raise ValueError("images: no layout with a road to measure")
    lo, hi = np.quantile(w, DOMAIN_QUANTILES)
    q1, q3 = np.quantile(w, (0.25, 0.75))
    out = {
        "input_size": int(a.shape[1]),
        "train_width": round(float(np.median(w)), 2),
        "train_widths": [round(float(lo), 2), round(float(hi), 2)],
        "train_widths_quartiles": [round(float(q1), 2), round(float(q3), 2)],
        "samples": int(len(w)),
        "estimator": "roadgraph.domain.measure_widths",
    }
    if note:
        out["source"] = note
    return out


def merge_domains(earlier: dict | None, later: dict) -> dict:
    """The domain of a model fine-tuned on ``later``'s data from weights trained on ``earlier``'s:
    ``train_widths`` spans both ranges, ``train_width`` and ``input_size`` are the later run's
    (the data the weights saw last). ``earlier=None`` -> ``later``."""
    if not earlier:
        return dict(later)
    out = dict(later)
    lo = min(float(earlier["train_widths"][0]), float(later["train_widths"][0]))
    hi = max(float(earlier["train_widths"][1]), float(later["train_widths"][1]))
    out["train_widths"] = [round(lo, 2), round(hi, 2)]
    out["samples"] = int(earlier.get("samples", 0)) + int(later.get("samples", 0))
    return out


def run_domain(layouts: Callable[[int], np.ndarray], earlier: dict | None = None) -> dict:
    """The training domain a run records in its model files (``extra["domain"]``): the clean
    layouts of its first :data:`DOMAIN_STEPS` steps (``layouts(step)``: (n, s, s) clean road masks,
    as the run draws them) measured by :func:`measure_domain`, merged by :func:`merge_domains`
    with ``earlier``, the domain recorded by the model a fine-tuning run starts from (``None``:
    none)."""
    measured = measure_domain(np.concatenate([layouts(step) for step in range(DOMAIN_STEPS)]), note=DOMAIN_NOTE)
    return merge_domains(earlier, measured)
