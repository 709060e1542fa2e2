"""
# Parse a network's noisy prediction with the restorer

A segmentation network does not give a clean mask: its road probability map has ragged
edges, specks, holes and gaps. [`roadgraph.corrupt`][roadgraph.corruption.corrupt] imitates
that damage (presets `mild`, `medium`, `strong`; `soft=True` gives probabilities). The learned
mask restorer ([`roadgraph.restore`][roadgraph.restoration.restore]) turns such a map back
into the probability of the clean layout, and `restore="auto"` runs it only where an input does
not look clean already.
"""

# %%
# Thirty-two synthetic layouts, damaged at the medium level as probability maps.
import matplotlib.pyplot as plt
import numpy as np

import roadgraph as rg

batch = rg.synth.generate(32, seed=3)
truth = batch.graphs()
noisy = rg.corrupt(batch.images, "medium", soft=True, seed=0)  # float32 in [0, 1]
iou = [((n > 0.5) & (c > 0)).sum() / ((n > 0.5) | (c > 0)).sum() for n, c in zip(noisy, batch.images)]
print(noisy.dtype, noisy.shape, f"median IoU of the map at 0.5 to the clean mask: {np.median(iou):.2f}")

# %%
# The classic parser on its own (hysteresis and the cleaning stage in front), and the shipped
# auto-encoder behind the restorer where needed.
plain = rg.Parser("classic").parse_batch(noisy)
robust = rg.Parser.preset("robust").parse_batch(noisy)  # rg.Parser("ae", restore="auto")
for name, graphs in [("classic", plain), ('ae, restore="auto"', robust)]:
    print(f"{name:20s} triplet F1 {rg.metrics.triplet_scores(graphs, truth)['f1']:.3f}")

# %%
# What the restorer sees and gives back, and the two parses of the first layouts.
restored = rg.restore(noisy[:3])
fig, axes = plt.subplots(3, 3, figsize=(9, 9))
for row, i in enumerate(range(3)):
    axes[row, 0].imshow(noisy[i], cmap="gray", vmin=0, vmax=1)
    axes[row, 1].imshow(restored[i], cmap="gray", vmin=0, vmax=1)
    axes[row, 2].imshow(batch.images[i], cmap="gray")
    for g, colour in [(plain[i], "tab:blue"), (robust[i], "tab:orange")]:
        for a, b in g.edges:
            axes[row, 2].plot(*g.nodes[[a, b]].T, color=colour, lw=2)
for ax, title in zip(axes[0], ["noisy probability map", "restored", "on the clean mask: classic (blue), ae + restorer (orange)"]):
    ax.set_title(title, fontsize=9)
for ax in axes.flat:
    ax.axis("off")
fig.tight_layout()
