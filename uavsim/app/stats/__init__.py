"""Statistics over runs and seeds: finding and grouping runs (``runs``), rliable interval estimates
(``intervals``), the aggregate report of ``uavsim sweep --report`` (``report``).
"""
