"""Batch planning: many plans at once, on Dask (``mavplan batch``).

jobs (a folder of scenarios or a table of start/goal pairs, read lazily) -> chunks on Dask
workers (:mod:`.cluster`) -> each job planned and judged over sampled threat fields
(:mod:`.work`) -> rows streamed to Parquet parts, merged into Parquet and CSV, resumable
(:mod:`.results`) -> a summary table and figure (:mod:`.summary`). Imports planning and the
mission files, never the link, the simulator or the replanner.
"""
