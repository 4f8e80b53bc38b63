"""The model layer: what a system *is*, independent of any method that judges it.

``expressions`` (the whitelist grammar of kernel expressions), ``basis`` (kernel bases m(τ)
with dm/dτ = M m), ``kernels`` (kernels written as expressions -> a basis and coefficients,
Remark 11; built on ``exppoly``, the exponential-polynomial algebra, ``derived_basis``, the
smallest basis spanning given entries, and ``projection``, the L2 approximation in a given
basis), ``system`` (:class:`DelaySystem`, also from kernels), ``supply`` (supply rates) and
``uncertainty`` (linear-fractional uncertainty, eqs 54-56).  Imports nothing above it;
``system`` imports ``kernels``, never the reverse.
"""
