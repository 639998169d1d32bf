"""The run log in memory: arrays recorded sample by sample (`LogBuffer`).

The run folder that keeps a log on disk is the application's (`coop_pin.app.runs`).
"""

from .buffer import LogBuffer

__all__ = ["LogBuffer"]
