"""The edges: system files and JSON (``files``), the command line (``cli``), plots
(``plot``), the figures of reports and docs (``figures``), reports (``report``), the
paper's Section 4 (``reproduce``) and python-control helpers (``control``).  Nothing in
the layers below imports this package.
"""
