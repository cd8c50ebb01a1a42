"""The primordium: its layout (Eqs 8-14), meshes, polarity switch (Eq. 30), active strain (Eq. 31),
c4 readings, the transfer of fields between the chemistry's and the mechanics' meshes, and units.

These are the model's own objects, independent of files and runs.  Modules here import the
solvers (``llpmodel.chem``, ``llpmodel.mech``), :mod:`llpmodel.coupling.files` and
:mod:`llpmodel.coupling.limits`, and each other; nothing above them.
"""
