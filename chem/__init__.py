"""Reaction-diffusion of W, F, c4, c7 (Allena & Maini 2014, Eqs 1-4, 15-26) with FiPy.

Knows nothing of cells or mechanics: it takes a triangle mesh, the front
indicator per triangle and the coefficients.
"""

from llpmodel.chem.model import SPECIES, VARIANTS, Coefficients, Gates
from llpmodel.chem.solver import ReactionDiffusion
from llpmodel.chem.stepping import StepControl, Stepper, integrate

__all__ = ["SPECIES", "VARIANTS", "Coefficients", "Gates", "ReactionDiffusion",
           "StepControl", "Stepper", "integrate"]
