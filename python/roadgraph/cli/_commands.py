"""Every ``roadgraph`` command: the module that registers its options and its line in
``roadgraph --help``. The one place those lines are written; ``roadgraph --help`` lists them
without importing the command modules (which import the library), and
:func:`roadgraph.cli._common.add_command` reads a command's line from here."""

from __future__ import annotations


class CLIError(Exception):
    """A problem the user can fix; printed as one line, exit code 2."""


#: command -> (module of ``roadgraph.cli``, one line of help)
COMMANDS: dict[str, tuple[str, str]] = {
    "demo": ("demo", "parse synthetic layouts, their network-like predictions and a small map; score and draw them"),
    "parse": ("parse_cmd", "parse road layout images into graphs (JSON + overlay PNG)"),
    "eval": ("parse_cmd", "topology accuracy, node count and speed of a parser on labelled layouts"),
    "parse-map": ("map_cmd", "parse a large road map by tiles into one graph"),
    "eval-map": ("map_cmd", "score a map graph against ground truth (junction F1, APLS, length ratio)"),
    "fuse": ("drive_cmd", "fuse ego frames and their poses into one road graph (metres)"),
    "osm-drive": ("drive_cmd", "simulate a drive on OpenStreetMap: ego frames, noisy poses, driven truth"),
    "corrupt": ("corrupt_cmd", "write a prediction-like corrupted copy of a road mask or map"),
    "restore": ("restore_cmd", "restore a noisy road mask or probability map with the learned restorer"),
    "train": ("train_cmd", "train the self-supervised graph auto-encoder (or the supervised baseline)"),
    "train-restorer": ("train_cmd", "train the mask restorer (noisy mask -> clean road probability; roadgraph.restore)"),
    "calibrate": ("train_cmd", "choose a model's inference thresholds on validation data and write them into a copy"),
    "experiment": ("experiment_cmd", "run a grid of training variants x seeds (train, calibrate, evaluate) and summarise it"),
    "osm-patches": ("osm_cmd", "ego-centric BEV patches with ground-truth graphs and labels from an .osm.pbf"),
    "osm-raster": ("osm_cmd", "the whole region of an .osm.pbf as one binary map + ground-truth graph"),
}
