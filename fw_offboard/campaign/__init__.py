"""``fw-offboard campaign``: many dispersed runs of the single-flight path, with statistics.

- `fw_offboard.campaign.spec`: the spec (``SPEC.toml``) and its checks
- `fw_offboard.campaign.draws`: each run's seed, dispersed values and config
- `fw_offboard.campaign.batches`: a batch of runs, flown one by one (``runner.run``)
- `fw_offboard.campaign.executors`: a local process pool or a Dask cluster
- `fw_offboard.campaign.store`: the part files and ``results.parquet``
- `fw_offboard.campaign.stats`: Wilson interval and percentiles (``campaign.json``)
- `fw_offboard.campaign.report`: ``report.html``
- `fw_offboard.campaign.driver`: one campaign end to end, and what ``replay`` rebuilds

See ``docs/campaigns.md``. This ``__init__`` imports nothing heavy (no pyarrow, no dask).
"""

from __future__ import annotations
