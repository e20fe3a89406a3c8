"""Live threat input: reports checked and converted (:mod:`.intake`), the threat set
(:mod:`.store`), and the feed that rate-limits, applies and coalesces them into replan
batches (:mod:`.feed`). No I/O and no link: the replanner hands messages in.
"""
