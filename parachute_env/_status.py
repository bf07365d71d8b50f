"""Why a trajectory stopped: the status codes, written once.

Plain module-level ints, because the compiled kernels (:mod:`parachute_env._kernels`) read them as
globals, which numba freezes into the machine code; :class:`parachute_env.simulate.Status` is
built from every upper-case name here, in this order. The kernels' cache digest folds this module
in, so a changed code is never served from a stale cache.
"""

RUNNING = -1  # still airborne: never in a returned result
LANDED = 0  # reached the ground, or crossed every level
DIVERGED = 1  # non-finite state, or |u, v, w, p, q| above the divergence limit
SINGULAR = 2  # the next step would reach the theta (or phi) limit
TIMEOUT = 3  # still airborne at max_time
