"""Placeholder: the propeller module is being written (constants are the contract)."""

BANSHEE_DIAMETER_M = 26 * 0.0254
BANSHEE_K_T0 = 0.0
BANSHEE_K_T1 = 0.0
