"""Pure helpers of the real robot: sensor calibration, grid-cell motion control and the
sensor buffer."""
