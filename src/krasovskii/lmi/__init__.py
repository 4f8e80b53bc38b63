"""LMI programs built from the Liapunov-Krasovskii functional (20).

Pure construction lives here; :mod:`krasovskii.solve` solves a program and checks its
certificate.
"""
