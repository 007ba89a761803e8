"""FMI-side tables and writers that need no FMI runtime.

``variables`` lists every FMU variable once (name, type, causality, unit, bounds, start); the
slaves in ``fmu_src/`` register from it and ``build_fmu.py`` completes modelDescription.xml from
it.  ``model_description`` rewrites what pythonfmu cannot express (UnitDefinitions, units,
min/max, enumerations, DefaultExperiment); ``ssp`` writes the SSP 1.0 system structure.
Nothing here imports pythonfmu or fmpy.
"""
