"""
# Evaluate on a labelled folder

A labelled folder holds PNG masks and a `labels.csv` (`file,label`: the topology label of each
layout, "left front right" as bits). `roadgraph osm-patches` makes one from an OpenStreetMap
extract: ego-centric patches of the road network with their ground-truth graphs and labels.
The command line scores a parser on such a folder with
`roadgraph eval --method M --labels DIR/labels.csv DIR`; here the same in Python, for the
classic parser and the shipped auto-encoder.
"""

# %%
# Cut 120 labelled patches out of the Helsinki fixture.
import numpy as np
from _paths import fixture, workdir

import roadgraph as rg
from roadgraph.cli import main as roadgraph
from roadgraph.data.io import read_labelled_folder

folder = workdir() / "patches"
roadgraph(["osm-patches", str(fixture("helsinki-small.osm.pbf")), "--count", "120", "--seed", "0", "--out", str(folder)])
images, labels = read_labelled_folder(folder)
images = np.stack(images)
print(images.shape, "labels:", np.bincount(labels, minlength=9))

# %%
# Topology accuracy, average node count and exceeding ratio (the paper's measures).
for method in ["classic", "ae"]:
    scores = rg.metrics.evaluate_topology(rg.Parser(method).parse_batch(images), labels)
    print(f"{method:8s}", {k: (round(v, 3) if isinstance(v, float) else v) for k, v in scores.items() if np.isscalar(v)})

# %%
# The same folder with prediction-like damage (labels unchanged), parsed behind the restorer.
noisy = rg.corrupt(images, "medium", seed=0)
for restore in [False, "auto"]:
    scores = rg.metrics.evaluate_topology(rg.Parser("ae", restore=restore).parse_batch(noisy), labels)
    print(f"ae, medium damage, restore={restore!r}: accuracy {scores['accuracy']:.3f}")
