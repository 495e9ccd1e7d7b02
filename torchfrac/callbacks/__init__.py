"""The run loop's callbacks and writers, each on a schedule and owning its piece of the checkpoint
(torchfrac.callbacks.base); Simulation (torchfrac.simulation) keeps the clock, the loop and the stop criteria."""

from torchfrac.callbacks.base import Callback, merge_states
from torchfrac.callbacks.ramp import RAMP_BLOCK, LoadRamp
from torchfrac.callbacks.sampler import Sampler
from torchfrac.callbacks.schedules import (
    AnyOf,
    BlockInterval,
    EverySample,
    SampleInterval,
    Schedule,
    SpecifiedTimes,
    TimeInterval,
    WallTimeInterval,
)
from torchfrac.callbacks.treadmill import SPONGE_BLOCK, Sponge, TreadmillWindow
from torchfrac.callbacks.watchdog import Watchdog, freeze
from torchfrac.callbacks.writers import Checkpointer, CheckpointKeeper, Snapshots, Streams

__all__ = ["RAMP_BLOCK", "SPONGE_BLOCK", "AnyOf", "BlockInterval", "Callback", "CheckpointKeeper", "Checkpointer",
           "EverySample", "LoadRamp", "SampleInterval", "Sampler", "Schedule", "Snapshots", "SpecifiedTimes",
           "Sponge", "Streams", "TimeInterval", "TreadmillWindow", "WallTimeInterval", "Watchdog", "freeze",
           "merge_states"]
