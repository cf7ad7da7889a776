"""The MCAP log of a run (I/O layer).

``sink``     McapSink: the episode's log, channel by channel (the ``navexp.State`` schema, Foxglove scenes)
``writer``   FastWriter: the block-vectorised MCAP writer under the sink
``reader``   read_log: the bounded, validating reader of a navexp log (replay, report)
``salvage``  ``python -m navexp.log.salvage``: recover a killed run's log up to its last complete chunk
"""
