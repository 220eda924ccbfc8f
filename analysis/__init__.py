"""chute-study analysis: pure functions from the run's netCDF datasets to numbers,
figures and a report. Never imports LAMMPS nor runs a simulation.
"""
