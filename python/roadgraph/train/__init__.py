"""Training of the graph auto-encoder: :func:`~.loop.train` / :class:`~.loop.TrainConfig`
(mixed synthetic + real batches, checkpoints, exact resume, supervised baseline),
:mod:`.data` (batches, mask folders), :mod:`.validate` (triplet F1, topology accuracy)."""

__all__ = ["train", "TrainConfig"]


def __getattr__(name):
    if name in __all__:
        from . import loop

        return getattr(loop, name)
    raise AttributeError(f"module 'roadgraph.train' has no attribute {name!r}")
