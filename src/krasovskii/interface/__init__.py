"""The edges: system files and JSON (``files``), the command line (``cli``), plots
(``plot``), reports (``report``) and the paper's Section 4 (``reproduce``).  Nothing in the
layers below imports this package.
"""
