"""The robot model that derive/ and runtime/ share (numpy and PyYAML only, never SymPy).

* :mod:`.spec`: load and validate a robot spec file (`robots/*.yaml`); its field checks are
  :mod:`.spec_fields`, its YAML reader (refusing duplicate keys) :mod:`.spec_yaml`.
* :mod:`.chain`: the neutral serial chain (fixed placements, joint axes, bodies, tool frame)
  that a DH table (and later a URDF file) becomes.
* :mod:`.parameters`: the parameter vectors (thesis 16 per body (2.97), standard 10) and their
  layout.
* :mod:`.functions`: the table of generated functions (names, inputs, shapes, units, equations).
"""

#: regdyn's version: recorded in every generated file's manifest (regdyn.__version__ too)
__version__ = "0.1.0"
