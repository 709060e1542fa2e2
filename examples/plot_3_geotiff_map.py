"""
# A GeoTIFF map to GeoJSON and an osmnx graph

A georeferenced road map is read by windows: the CRS and the transform come from the file, the
graph is parsed strip by strip and merged, and it converts to GeoJSON (WGS84 longitude /
latitude) and to an osmnx-style `MultiDiGraph` (node `x` / `y` in the graph's `crs`, WGS84 by
default; edge `length` in metres). The map here is rasterised from a small OpenStreetMap extract of Helsinki with
`roadgraph osm-raster` (a 1-bit GeoTIFF in the region's UTM zone), which also writes its
ground-truth graph.
"""

# %%
# Rasterise the OSM fixture into a GeoTIFF with its truth.
import json

import osmnx as ox
from _paths import fixture, workdir

from roadgraph.cli import main as roadgraph
from roadgraph.maps import parse_geotiff

out = workdir()
roadgraph(
    ["osm-raster", str(fixture("helsinki-small.osm.pbf")), "--out", str(out / "map.tif"), "--graph", str(out / "truth.json")]
)

# %%
# Parse the GeoTIFF (the same as `roadgraph parse-map map.tif --out graph.json --geojson graph.geojson`).
gf = parse_geotiff(out / "map.tif")
print(gf.crs, f"{gf.scale():.4f} m/px,", gf.graph)
gf.save(out / "graph.json")
geojson = gf.to_geojson()
(out / "graph.geojson").write_text(json.dumps(geojson))
print(len(geojson["features"]), "GeoJSON features; first:", geojson["features"][0]["geometry"])

# %%
# Score it against the OSM truth (junction F1, APLS; `docs/map-metrics.md`).
roadgraph(["eval-map", str(out / "graph.json"), str(out / "truth.json")])

# %%
# The osmnx graph: plot it with osmnx and sum the road length.
G = gf.to_networkx()
print(G.graph["crs"], G.number_of_nodes(), "nodes,", G.number_of_edges(), "directed edges")
print(f"road length {sum(d['length'] for _, _, d in G.edges(data=True)) / 2:.0f} m")
fig, ax = ox.plot_graph(
    G, node_size=12, edge_linewidth=1.5, bgcolor="white", node_color="tab:red", edge_color="tab:gray", show=False, close=False
)
