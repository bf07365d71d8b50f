"""The paper's stochastic analysis (densities, moments, group drop) on top of :mod:`parachute_env`.

Built in a later issue; the package exists so the layout of the project is in place.
"""
