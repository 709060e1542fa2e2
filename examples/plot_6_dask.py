"""
# Parse a map on a Dask cluster

`engine="dask"` parses a map's rows of tiles as Dask tasks: the workers open the raster
themselves (each reads its own windows), the calling process merges the tile graphs, and the
graph equals the single-process one. On a real cluster, start `dask scheduler` and
`dask worker tcp://HOST:8786` on each machine (roadgraph installed, the map at the same path)
and pass `scheduler="tcp://HOST:8786"`; here a local cluster of two workers, in this process
(`processes=False`: no worker start-up, the Rust core releases the GIL).
"""

# %%
# A GeoTIFF map from the OSM fixture, as in the GeoTIFF example.
import time

import numpy as np
from _paths import fixture, workdir
from distributed import Client, LocalCluster

from roadgraph.cli import main as roadgraph
from roadgraph.maps import parse_geotiff

out = workdir()
roadgraph(
    ["osm-raster", str(fixture("helsinki-small.osm.pbf")), "--out", str(out / "map.tif"), "--graph", str(out / "truth.json")]
)

# %%
# One process, then the cluster.
t = time.perf_counter()
local = parse_geotiff(out / "map.tif")
print(f"local: {local.graph} in {time.perf_counter() - t:.2f} s")

with (
    LocalCluster(n_workers=2, threads_per_worker=1, processes=False, dashboard_address=None) as cluster,
    Client(cluster) as client,
):
    t = time.perf_counter()
    dask = parse_geotiff(out / "map.tif", engine="dask", client=client)
    print(f"dask:  {dask.graph} in {time.perf_counter() - t:.2f} s on {len(client.scheduler_info()['workers'])} workers")

# %%
# The same graph, node for node.
same = np.array_equal(local.graph.nodes, dask.graph.nodes) and np.array_equal(local.graph.edges, dask.graph.edges)
print("identical graphs:", same)
