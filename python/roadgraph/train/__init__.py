"""Training of the graph auto-encoder: :func:`~.loop.train` / :class:`~.config.TrainConfig`
(mixed synthetic + real batches, checkpoints, exact resume, supervised baseline),
:mod:`.data` (batches, mask folders, weighted mixes of generator settings), :mod:`.validate`
(triplet F1, topology accuracy), :mod:`.calibrate` (inference settings chosen on validation
data: :func:`~.calibrate.calibrate`, :func:`~.calibrate.write_calibrated`), :mod:`.restorer`
(the mask restorer's training: :func:`~.restorer.train_restorer`)."""

__all__ = ["train", "TrainConfig", "write_calibrated", "train_restorer", "RestorerTrainConfig"]

# ``roadgraph.train.calibrate`` stays the module (a same-named function would be shadowed by
# it once imported); call ``roadgraph.train.calibrate.calibrate(...)``.
_FROM = {
    "train": "loop",
    "TrainConfig": "config",
    "write_calibrated": "calibrate",
    "train_restorer": "restorer",
    "RestorerTrainConfig": "restorer",
}


def __getattr__(name):
    if name in _FROM:
        import importlib

        return getattr(importlib.import_module(f"{__name__}.{_FROM[name]}"), name)
    raise AttributeError(f"module 'roadgraph.train' has no attribute {name!r}")
