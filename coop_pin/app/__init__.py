"""The application on top of the core: the command line, run folders, figures, playback, sweeps.

The core (`coop_pin` without `app`) never imports this package (an import-linter contract in
pyproject.toml): a library user gets the scene, the models, the plants, the controllers, the loop
and the metrics without matplotlib, meshcat or dask.
"""
