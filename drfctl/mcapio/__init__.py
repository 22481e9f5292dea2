"""drfctl's MCAP files, one concept per module.

``framing``: the writer, the tolerant reader and a file's kind without a full decode;
``foxglove``: Foxglove schemas and message builders; ``cycles``: the run log's cycle message
(its one field table); ``source``: what a file embeds to be re-run (profiles, URDF, stream)
and loading it back from memory; ``runlog``: writing a run log and :func:`open_run_log`;
``recording``: RP-1 controller stream recordings.
"""
