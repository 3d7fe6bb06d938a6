"""tracdyn: torsional dynamics of railway traction drives on FMI 2.0 co-simulation.

Sub-packages: ``dsl`` (the modelling layer), ``codegen`` (C and
modelDescription.xml), ``runtime`` (hand-written C: FMI functions, solvers,
events), ``builder`` (flatten -> generate -> compile -> zip), ``assembly`` (a
topology of our FMUs as one component and one FMU), ``master`` (co-simulation
of FMUs; knows no components) and ``analysis`` (linearisation, modes, sweeps).
"""
__version__ = "0.1.0"
