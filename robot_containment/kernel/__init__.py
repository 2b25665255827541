"""The compiled law (the `_kernel` extension, built from the C files of this folder) and its
bindings (`binding.py`; `estimates.py` for the adaptive law's estimates): internal, no public names.

Users reach the kernel through `robot_containment.control.Controller` and
`robot_containment.sim.simulate`.
"""

__all__: list[str] = []
