"""Steering controllers and Stable-Baselines3 training on top of the ParachuteGlide environments.

Built in a later issue; the package exists so the layout of the project is in place.
"""
