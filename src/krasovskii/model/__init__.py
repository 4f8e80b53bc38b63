"""The model layer: what a system *is*, independent of any method that judges it.

``expressions`` (the whitelist grammar of kernel expressions), ``basis`` (kernel bases m(τ)
with dm/dτ = M m), ``kernels`` (kernels written as expressions -> a basis and coefficients,
Remark 11), ``system`` (:class:`DelaySystem`), ``supply`` (supply rates) and
``uncertainty`` (linear-fractional uncertainty, eqs 54-56).  Imports nothing above it.
"""
