"""The cell engine (:mod:`.engine`: one executor interface, in this process, a process pool or Dask) and the
sweeps that run on it: the sweep file, the cells, their tasks, the store, the cluster, the outputs and plots.
Imports every layer below the commands."""
