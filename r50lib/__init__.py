"""r50lib: a research companion for Budiyono & Wibowo, "Optimal Tracking Controller
Design for a Small Scale Helicopter".

The package follows the paper: :mod:`r50lib.model` (eqs. 1-14 and the appendix),
:mod:`r50lib.riccati` (eqs. 15-33), :mod:`r50lib.tracking` (eqs. 34-44),
:mod:`r50lib.limits` (eqs. 45-48).
"""

__version__ = "0.1.0"
