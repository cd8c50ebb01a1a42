"""Designs, emulators, sensitivity and history matching on the unit cube (docs/calibration.md).

Generic machinery, with no knowledge of the model: a design lives on [0, 1]^d, an input may be
categorical (a coordinate u in [0, 1) read as level floor(u k) of k), and a simulator is any
function from design points to named outputs.  Imports nothing of the package.
"""
