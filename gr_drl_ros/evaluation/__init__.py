"""Offline evaluation: the paper's experiments (sweeps over conditions), recognition of
recorded bags, calibration of the recogniser's temperature, reports and plots."""
