"""The MCAP log of a run (I/O layer).

``sink``           McapSink: the episode's log, channel by channel (the ``navexp.State`` schema, Foxglove scenes)
``writer``         McapBlockWriter: a minimal MCAP writer that writes pre-encoded /state blocks (under the sink)
``mcap_encode``    the writer's record encoders (strings, Message rows, Message Index, summary)
``mcap_format``    the MCAP magic and opcodes shared by writer and reader
``reader``         read_log, NavexpLog: the bounded, validating reader of a navexp log (replay, report)
``records``        the reader's bounds-checked record parser (ByteCursor, stream_records)
``limits``         LogError, the reader's size caps, open_regular, bounded chunk decompression
``state_schema``   decode_state: /state decoded with the embedded protobuf schema
``stored_config``  parse_config: the stored config YAML, parsed safely and validated
``log_index``      read_log_index: what a finished log's summary declares, read from its tail
``salvage``        ``python -m navexp.log.salvage``: recover a killed run's log up to its last complete chunk
"""
