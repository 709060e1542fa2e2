"""
# Parse a road layout

A road layout is a bird's-eye-view mask, road = nonzero, 128 x 128 px for the networks (any
size for the classic parser). [`roadgraph.parse`][roadgraph.parsing.parse] turns one mask
into a [`Graph`][roadgraph.graph.Graph]: road joints as nodes (pixel coordinates, x right,
y down), their connectivity as edges. Here the layouts come from the synthetic generator,
which also gives their exact ground-truth graphs.
"""

# %%
# Generate 200 synthetic layouts with their exact graphs, and parse them with the classic
# skeleton parser (`rg.Parser.preset("fast")`): one by one with `.parse`, or all at once with
# `.parse_batch` (the same graphs, faster). `rg.parse(image)` alone uses the default preset.
import matplotlib.pyplot as plt

import roadgraph as rg

batch = rg.synth.generate(200, seed=1)  # images (200, 128, 128) uint8 0/1
truth = batch.graphs()
parser = rg.Parser.preset("fast")  # the classic skeleton parser
print(parser, "- the default of rg.parse:", rg.Parser.default())
graphs = [parser.parse(image) for image in batch.images[:4]]
for g, t in zip(graphs, truth):
    print(
        f"parsed {g.num_nodes} nodes / {g.num_edges} edges (truth {t.num_nodes} / {t.num_edges}), topology label {rg.topology_label(g)}"
    )

# %%
# Score the parse of all 200 against the truth with the paper's triplet matching (a node,
# an edge, a node; boxes of 0.1 x the image size around the nodes).
all_graphs = parser.parse_batch(batch.images)
print(rg.metrics.triplet_scores(all_graphs, truth))

# %%
# Draw each mask with its parsed graph.
fig, axes = plt.subplots(1, 4, figsize=(12, 3.2))
for ax, image, g in zip(axes, batch.images, graphs):
    ax.imshow(image, cmap="gray")
    for a, b in g.edges:
        ax.plot(*g.nodes[[a, b]].T, color="tab:orange", lw=2)
    ax.scatter(*g.nodes.T, color="tab:red", s=25, zorder=3)
    ax.set_title(f"label {rg.topology_label(g)}")
    ax.axis("off")
fig.tight_layout()

# %%
# A graph converts to networkx and back, and saves as JSON (with an overlay picture).
G = graphs[0].to_networkx()
print(G)
print(rg.Graph.from_json(graphs[0].to_json()).num_nodes == graphs[0].num_nodes)
