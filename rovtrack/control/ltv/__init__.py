"""The LTV MPC (``controller.kind: ltv_mpc``): the paper's increment MPC on the plant's exact
discretisation, linearised along a rolled-out nominal (see :mod:`.controller`)."""

from rovtrack.control.ltv.config import LtvMpcConfig
from rovtrack.control.ltv.controller import LtvMpc

__all__ = ["LtvMpc", "LtvMpcConfig"]
