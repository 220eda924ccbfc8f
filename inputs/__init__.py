"""The data of inputs/ as the package `study.inputs` (pyproject.toml maps it here).

Only so that `importlib.resources` finds `inputs/fidelity/*.toml` in an editable install
(setuptools' editable finder needs a regular package for a directory mapped outside its
parent package) as in a wheel; read the files through `study.resources`. No code.
"""
