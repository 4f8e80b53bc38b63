"""LMI programs built from the Liapunov-Krasovskii functional (20), and their solving.

Pure construction: ``blocks`` (shared algebra on three back ends), ``program`` (named
variables and blocks), ``data`` (per-r window data), ``analysis`` (49), (52),
``dissipative`` (33), Theorem 1, (40), ``robust`` Theorem 2, (67), the robust (40) with
Lemma 6 (59).  ``solve`` (a package) calls the solver and re-checks every block of the
certificate in float64.  Imports the model layer only.
"""
