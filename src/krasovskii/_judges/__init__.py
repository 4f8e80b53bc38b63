"""The independent judges of a model: they answer without any LMI.

``spectrum`` (rightmost characteristic roots), ``frequency`` (transfer function and true
L2 gain), ``simulation`` (time responses).  They see the kernel's own minimal basis only.
Imports the model layer, nothing above it.
"""
