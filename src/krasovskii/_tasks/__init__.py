"""The tasks users call: each combines LMIs (``krasovskii._lmi``) with the judges.

``stability`` (49)+(52), ``dissipativity`` (33)+(49) and robust (67), ``synthesis``
(Theorems 1 and 2, tuning), ``sweep`` (stability intervals in r), and ``results`` (the
result types they return).  Imports model, lmi and judges; never the interface.
"""
